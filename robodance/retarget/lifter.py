"""A learned lift from 2-D keypoints to 3-D arm-bone directions, run by onnxruntime (no torch).

The image cannot tell whether a bone leans toward the camera or away from it; the "in front"
prior of :mod:`robodance.retarget.lifting` guesses toward. The lifter is a small temporal
convolutional network in the manner of VideoPose3D (Pavllo et al., "3D human pose estimation in
video with temporal convolutions and semi-supervised training", CVPR 2019): dilated 1-D
convolutions over a window of :data:`RECEPTIVE_FIELD` frames of 2-D body keypoints (the centre
frame's arm bones are the output), so it can use how the arms move and how the body is turned.
It is trained only on data the project makes itself: the procedural corpus' 3-D truth filmed by
random cameras, with detector noise and dropouts (:mod:`robodance.retarget.lifter_train`,
``make lifter``), and ships as ONNX beside this module.

Input features (:func:`features`): for each of :data:`INPUT_KEYPOINTS`, the body-plane point
relative to the neck in shoulder widths (the sequence's median), and whether it was seen; the
face is left out (sources disagree on it: BVH has no eyes or ears and its "nose" is the head
joint). Output (:meth:`Lifter.directions`): (T, 4, 3) unit directions of
:data:`OUTPUT_BONES` in the robot frame of :mod:`~robodance.retarget.lifting` (x toward the
camera, y image right, z up).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F32, F64, Bool
from robodance.errors import ModelError
from robodance.io import onnx_session
from robodance.pose.skeleton import index_of

__all__ = [
    "DEFAULT_LIFTER",
    "INPUT_KEYPOINTS",
    "OUTPUT_BONES",
    "RECEPTIVE_FIELD",
    "Lifter",
    "default_lifter",
    "features",
    "target_directions",
]

log = logging.getLogger(__name__)


#: The body keypoints the lifter sees (COCO-18 names; no face).
INPUT_KEYPOINTS: Final[tuple[str, ...]] = (
    "neck", "r_shoulder", "r_elbow", "r_wrist", "l_shoulder", "l_elbow", "l_wrist",
    "r_hip", "r_knee", "r_ankle", "l_hip", "l_knee", "l_ankle",
)  # fmt: skip
#: The bones it lifts, (parent, child), in the order of :data:`robodance.retarget.lifting.BONES`.
OUTPUT_BONES: Final[tuple[tuple[str, str], ...]] = (
    ("r_shoulder", "r_elbow"),
    ("r_elbow", "r_wrist"),
    ("l_shoulder", "l_elbow"),
    ("l_elbow", "l_wrist"),
)
#: Frames the network sees for one output frame (centred on it), 3^4 with dilations 1, 3, 9, 27.
RECEPTIVE_FIELD: Final[int] = 81
#: Features per frame: (y, z, seen) per input keypoint.
NUM_FEATURES: Final[int] = 3 * len(INPUT_KEYPOINTS)
#: The shipped model, trained by ``make lifter``.
DEFAULT_LIFTER: Final[Path] = Path(__file__).resolve().parent / "models" / "lifter.onnx"
#: Format of the model's ``metadata_props`` (``robodance.format`` / ``robodance.version``).
FORMAT: Final[str] = "robodance-lifter"
VERSION: Final[str] = "1.0"

_INPUT_IDX: Final[npt.NDArray[np.int64]] = np.array([index_of(k) for k in INPUT_KEYPOINTS])
_NECK: Final[int] = index_of("neck")


def features(points: F64, good: Bool, scale: float) -> F32:
    """(T, :data:`NUM_FEATURES`) float32 lifter input from body-plane points.

    Args:
        points: (T, 18, 2) body-plane points ``(y, z)`` (as :func:`~robodance.retarget.lifting.
            prepare_keypoints` returns them: gaps filled, filtered).
        good: (T, 18) bool, which points were seen.
        scale: The dancer's shoulder width in the points' units (> 0).
    """
    rel = (points[:, _INPUT_IDX] - points[:, _NECK : _NECK + 1]) / scale  # (T, K, 2)
    seen = good[:, _INPUT_IDX]
    rel = np.where(seen[..., None], rel, 0.0)
    rel = np.clip(rel, -8.0, 8.0)
    out = np.concatenate([rel, seen[..., None].astype(np.float64)], axis=-1)
    return np.ascontiguousarray(out.reshape(points.shape[0], -1), dtype=np.float32)


def target_directions(points_3d: F64) -> tuple[F64, Bool]:
    """(T, 4, 3) unit directions of :data:`OUTPUT_BONES` from (T, 18, 3) robot-frame points, and
    (T, 4) where the bone has a length (the training target)."""
    out = np.zeros((points_3d.shape[0], len(OUTPUT_BONES), 3))
    ok = np.zeros((points_3d.shape[0], len(OUTPUT_BONES)), dtype=bool)
    for k, (p, c) in enumerate(OUTPUT_BONES):
        v = points_3d[:, index_of(c)] - points_3d[:, index_of(p)]
        n = np.linalg.norm(v, axis=-1)
        ok[:, k] = n > 1e-9
        out[ok[:, k], k] = v[ok[:, k]] / n[ok[:, k], None]
    return out, ok


class Lifter:
    """The lifting network in an onnxruntime session (load with :meth:`load`)."""

    def __init__(self, session: Any, meta: dict[str, Any], path: Path) -> None:
        self._sess = session
        self.meta = meta
        self.path = path
        self._input = session.get_inputs()[0].name
        self._output = session.get_outputs()[0].name

    @classmethod
    def load(cls, path: Path | None = None, *, threads: int = 1) -> Lifter:
        """Load a lifter ONNX file (default: the shipped :data:`DEFAULT_LIFTER`).

        Raises:
            ModelError: the file is missing, not ONNX, or not a robodance lifter of this version.
        """
        p = DEFAULT_LIFTER if path is None else Path(path)
        if not p.is_file():
            raise ModelError(f"{p}: the lifter model is missing; rebuild it with `make lifter`")
        try:
            sess = onnx_session(str(p), threads=threads)
        except Exception as e:  # onnxruntime raises its own exception classes
            raise ModelError(f"{p}: not a valid ONNX model ({type(e).__name__})") from e
        props = dict(sess.get_modelmeta().custom_metadata_map)
        if props.get("robodance.format") != FORMAT:
            raise ModelError(f"{p}: not a robodance lifter (format {props.get('robodance.format')!r})")
        major = props.get("robodance.version", "?").split(".")[0]
        if major != VERSION.split(".")[0]:
            raise ModelError(
                f"{p}: lifter version {props.get('robodance.version')}, this robodance reads {VERSION}"
            )
        meta = json.loads(props.get("robodance.meta", "{}"))
        if meta.get("receptive_field") != RECEPTIVE_FIELD or meta.get("inputs") != list(INPUT_KEYPOINTS):
            raise ModelError(f"{p}: lifter inputs do not match this robodance's (window or keypoints differ)")
        return cls(sess, meta, p)

    def run(self, feats: F32) -> F32:
        """Raw network output (T, 4·3) for (T, :data:`NUM_FEATURES`) features; the sequence is
        padded at both ends by repeating its first and last frame."""
        if feats.ndim != 2 or feats.shape[1] != NUM_FEATURES:
            raise ValueError(f"features must have shape (T, {NUM_FEATURES}), got {feats.shape}")
        half = RECEPTIVE_FIELD // 2
        padded = np.pad(feats, ((half, half), (0, 0)), mode="edge")[None].astype(np.float32)
        out = self._sess.run([self._output], {self._input: padded})[0]
        return np.asarray(out[0], dtype=np.float32)

    def directions(self, points: F64, good: Bool, scale: float) -> F64:
        """(T, 4, 3) unit robot-frame directions of :data:`OUTPUT_BONES` (see :func:`features`)."""
        t_count = points.shape[0]
        if t_count == 0:
            return np.zeros((0, len(OUTPUT_BONES), 3))
        raw = self.run(features(points, good, scale)).astype(np.float64).reshape(t_count, -1, 3)
        n = np.linalg.norm(raw, axis=-1, keepdims=True)
        return np.asarray(raw / np.maximum(n, 1e-9), dtype=np.float64)


_DEFAULT: dict[str, Lifter] = {}


def default_lifter() -> Lifter:
    """The shipped lifter, loaded once per process."""
    if "model" not in _DEFAULT:
        _DEFAULT["model"] = Lifter.load()
        log.debug("lifter %s loaded", DEFAULT_LIFTER)
    return _DEFAULT["model"]
