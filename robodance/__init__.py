"""robodance: a robot choreography driver.

Dance keypoints (OpenPose COCO-18) are imported or generated, retargeted to the joint angles of a
servo robot within its limits, checked, and played in MuJoCo or on Dynamixel servos.

Stages (imports follow the data flow): ``pose`` -> ``generate``; ``pose`` -> ``retarget`` ->
``backends`` -> ``play`` -> ``cli``, with ``robot`` (configs, choreography, safety) the contract
the later stages share. Heavy dependencies (torch, mujoco, the Dynamixel SDK, librosa) are
imported only in the modules that need them: docs/architecture.md lists them, and
tests/test_architecture.py checks the list against the source.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from robodance.errors import RobodanceError

__all__ = ["RobodanceError", "__version__"]

# The version lives in pyproject.toml only; `make setup` installs the package, which records it.
try:
    __version__ = version("robodance")
except PackageNotFoundError:  # a source tree on sys.path without `make setup`
    __version__ = "0+unknown"
