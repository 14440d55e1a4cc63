"""What a 2-D pose detector makes of the projected dancer: confidences, jitter, misses.

OpenPose-like output from clean projections, in this order:

1. **Confidence**: a per-keypoint level (wrists lowest, face highest, as OpenPose's COCO model
   reports them on dance video), a per-take offset and per-frame scatter, lowered by motion blur
   (image speed), never below 0.35 for a normal detection.
2. **Self-occlusion**: an ear turned away from the camera (or an eye, when the head turns far)
   is not detected.
3. **Jitter**: Gaussian pixel noise of SD ``noise_px`` (the take's value, in its metadata).
4. **Mis-detections**: a fraction ``low_conf`` of keypoint-frames get a confidence in
   [0.05, 0.3] and a larger position error (6 × the jitter + 3 px).
5. **Dropouts**: runs of missed detections (confidence 0) starting at random, with a mean length
   of 0.2 s, covering a fraction ``dropout`` of the keypoint-frames.
6. Points outside the image are missed; every missed point gets x = y = 0, as OpenPose writes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from robodance._types import F32, F64

__all__ = ["BASE_CONFIDENCE", "SensorModel", "detect"]


#: Typical confidence per COCO-18 keypoint (nose, neck, R sho/elb/wri, L sho/elb/wri, R hip/knee/
#: ankle, L hip/knee/ankle, R/L eye, R/L ear).
BASE_CONFIDENCE: Final[F64] = np.array(
    [0.88, 0.90, 0.82, 0.74, 0.66, 0.82, 0.74, 0.66, 0.70, 0.72, 0.70, 0.70, 0.72, 0.70, 0.86, 0.86, 0.78, 0.78]
)  # fmt: skip

#: Mean length of a dropout run (s).
DROPOUT_RUN_S: Final[float] = 0.2


@dataclass(frozen=True)
class SensorModel:
    """The detector's imperfections for one take.

    Attributes:
        noise_px: SD of the pixel jitter.
        dropout: Fraction of keypoint-frames missed in runs, in [0, 1).
        low_conf: Fraction of keypoint-frames that are low-confidence mis-detections, in [0, 1).
        occlusion: Whether ears and eyes turned away from the camera are missed.
    """

    noise_px: float
    dropout: float
    low_conf: float
    occlusion: bool = True

    def as_dict(self) -> dict[str, Any]:
        return {
            "noise_px": round(self.noise_px, 4),
            "dropout": self.dropout,
            "dropout_run_s": DROPOUT_RUN_S,
            "low_conf": self.low_conf,
            "occlusion": self.occlusion,
        }


def _hidden_face(points_cam: F64) -> npt.NDArray[np.bool_]:
    """(T, 18) True where an ear or eye faces away from the camera."""
    hidden = np.zeros(points_cam.shape[:2], dtype=bool)
    centre = (points_cam[:, 16] + points_cam[:, 17]) / 2  # between the ears
    to_cam = -centre / np.linalg.norm(centre, axis=-1, keepdims=True)  # camera at the origin
    for i, limit in ((16, -0.25), (17, -0.25), (14, -0.05), (15, -0.05)):
        out = points_cam[:, i] - centre  # ears point sideways, eyes forward and sideways
        cos = np.sum(out * to_cam, -1) / np.maximum(np.linalg.norm(out, axis=-1), 1e-9)
        hidden[:, i] = cos < limit
    return hidden


def _runs(
    rng: np.random.Generator, shape: tuple[int, int], rate: float, mean_len: float
) -> npt.NDArray[np.bool_]:
    """(T, K) mask of random runs covering about ``rate`` of the entries."""
    if rate <= 0:
        return np.zeros(shape, dtype=bool)
    mean_len = max(mean_len, 1.0)
    # Starts are Bernoulli(p) and lengths geometric(mean L): the covered fraction is
    # 1 - exp(-p L) (overlapping runs merge), so p = -ln(1 - rate) / L.
    p = -math.log1p(-rate) / mean_len
    starts = rng.random(shape) < p
    lengths = rng.geometric(1.0 / mean_len, size=shape)
    t = np.arange(shape[0])[:, None]
    ends = np.where(starts, t + lengths, 0)
    out: npt.NDArray[np.bool_] = np.maximum.accumulate(ends, axis=0) > t
    return out


def detect(
    rng: np.random.Generator,
    uv: F64,
    points_cam: F64,
    image_size: tuple[int, int],
    fps: float,
    model: SensorModel,
) -> tuple[F32, dict[str, float]]:
    """Turn clean projections into detector output.

    Args:
        rng: Random source.
        uv: (T, 18, 2) clean pixel positions.
        points_cam: (T, 18, 3) camera-frame metres (for occlusion).
        image_size: (width, height) px.
        fps: Frame rate (dropout runs and motion blur are in seconds).
        model: The imperfections.

    Returns:
        ``(keypoints, stats)``: (T, 18, 3) float32 x, y px and confidence; measured fractions
        (``dropped``, ``low_conf``, ``hidden``, ``outside``) of keypoint-frames.
    """
    n, k = uv.shape[:2]
    w, h = image_size
    conf = BASE_CONFIDENCE + rng.normal(0.0, 0.04) + rng.normal(0.0, 0.05, (n, k))
    speed = np.zeros((n, k))
    speed[1:] = np.linalg.norm(np.diff(uv, axis=0), axis=-1) * (720.0 / h) * (30.0 / fps)
    conf = np.clip(conf - 0.004 * speed, 0.35, 0.99)  # motion blur
    xy = uv + rng.normal(0.0, model.noise_px, uv.shape)

    bad = rng.random((n, k)) < model.low_conf
    conf = np.where(bad, rng.uniform(0.05, 0.3, (n, k)), conf)
    xy = np.where(bad[..., None], xy + rng.normal(0.0, 6 * model.noise_px + 3.0, uv.shape), xy)

    dropped = _runs(rng, (n, k), model.dropout, DROPOUT_RUN_S * fps)
    hidden = _hidden_face(points_cam) if model.occlusion else np.zeros((n, k), dtype=bool)
    outside = (
        (xy[..., 0] < 0)
        | (xy[..., 0] >= w)
        | (xy[..., 1] < 0)
        | (xy[..., 1] >= h)
        | (points_cam[..., 2] >= 0)
    )
    missed = dropped | hidden | outside
    conf = np.where(missed, 0.0, conf)
    xy = np.where(missed[..., None], 0.0, xy)
    kp = np.concatenate([xy, conf[..., None]], -1).astype(np.float32)
    stats = {
        "dropped": float(dropped.mean()),
        "low_conf": float((bad & ~missed).mean()),
        "hidden": float(hidden.mean()),
        "outside": float(outside.mean()),
    }
    return kp, stats
