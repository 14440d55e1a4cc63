"""The numpy array aliases every module types its signatures with (one home instead of a copy per
module). Imports only numpy: any layer may use it (tests/test_architecture.py)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["F32", "F64", "I64", "U8", "Bool"]

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
U8 = npt.NDArray[np.uint8]
Bool = npt.NDArray[np.bool_]
