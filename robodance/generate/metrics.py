"""Dance-generation metrics in numpy, adapted to 2-D upper-body COCO-18 keypoints.

All inputs are windows of ``(W, 18, 3)`` keypoints in the ``"normalized"`` frame (neck origin, y up,
unit = torso length) at ``fps``; a keypoint counts where its confidence is > 0.

* **Kinetic features** (FID_k, Div_k), after Bailando's ``extract_kinetic_features``
  (lisiyao21/Bailando ``utils/features/kinetic.py``): per joint the mean horizontal and vertical
  kinetic energy ``<v_x^2>``, ``<v_y^2>`` and the mean acceleration magnitude ``<|a|>``, with
  velocities and accelerations averaged over a +-2 frame window; torso lengths per second.
* **Geometric features** (FID_g, Div_g), after Bailando's Müller-style boolean features: the
  fraction of frames in which each of :data:`GEOMETRIC` holds (wrist above head, elbow bent, wrists
  crossed, hands together, arm out to the side, fast wrist, ...), thresholds in torso lengths.
* **FID**: both feature sets are z-scored with the *real* set's mean and std, then the Fréchet
  distance ``|mu_g - mu_r|^2 + Tr(S_g + S_r - 2 (S_g S_r)^(1/2))``; with few windows the
  covariances are rank-deficient, so ``1e-6 I`` is added (the reason the real-vs-real floor is
  always reported next to it).
* **Div**: mean pairwise Euclidean distance between the z-scored features of a set.
* **Jerk**: mean ``|d^3 p / dt^3|`` over joints and frames, torso lengths per s^3 (smoothness).
* **Bone-length consistency**: mean over bones and windows of the coefficient of variation of the
  2-D bone length within a window (0 = rigid). Real 2-D data is not 0: limbs foreshorten.
* **Long dances** (minutes, not windows): :func:`speed_profile` (mean joint speed per block: a
  dance that freezes shows it), :func:`repetition` (for every window, the RMS distance to the
  closest earlier window that does not overlap it: a dance that loops on one phrase has near-zero
  distances) and :func:`bone_profile` (mean bone lengths per block: a dance that drifts off the
  body's proportions shows it).
* **Next-frame accuracy**: the seed paper reports "accuracy" (18.2 % for its DNN) without defining
  it. We read it as the share of one-step-ahead predictions (teacher forcing: the model sees the
  true past) that land within ``ACC_RADIUS`` = 0.1 torso lengths of the true keypoint, i.e. a
  PCK@0.1 on the next frame. Copying the last frame scores high on this at 30 fps, which is why it
  is reported as a baseline next to it: the figure says little about dance quality.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from robodance._types import F32, F64
from robodance.pose.skeleton import (
    L_ELBOW,
    L_HIP,
    L_SHOULDER,
    L_WRIST,
    NECK,
    NOSE,
    R_ELBOW,
    R_HIP,
    R_SHOULDER,
    R_WRIST,
    UPPER_BODY_BONES,
)

__all__ = [
    "ACC_RADIUS",
    "FEATURE_JOINTS",
    "GEOMETRIC",
    "bone_consistency",
    "bone_profile",
    "diversity",
    "frechet_distance",
    "geometric_features",
    "jerk",
    "kinetic_features",
    "next_frame_accuracy",
    "repetition",
    "speed_profile",
    "windows",
]


#: Joints of the kinetic features: the upper body without the neck (the origin, never moving) and
#: without eyes and ears (absent from Kinect data and tied to the nose anyway).
FEATURE_JOINTS: Final[tuple[int, ...]] = (
    NOSE,
    R_SHOULDER,
    R_ELBOW,
    R_WRIST,
    L_SHOULDER,
    L_ELBOW,
    L_WRIST,
    R_HIP,
    L_HIP,
)
#: Radius of the next-frame accuracy, torso lengths.
ACC_RADIUS: Final[float] = 0.1


def windows(kp: F32, length: int, *, hop: int | None = None) -> list[F32]:
    """Cut ``(T, 18, 3)`` keypoints into windows of ``length`` frames (non-overlapping by default)."""
    hop = hop or length
    return [kp[s : s + length] for s in range(0, kp.shape[0] - length + 1, hop)]


def _smooth(x: F64, half: int = 2) -> F64:
    """Moving average over ``2 half + 1`` frames along axis 0, truncated at the edges."""
    n = x.shape[0]
    c = np.cumsum(np.concatenate([np.zeros((1, *x.shape[1:])), x]), axis=0)
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    out: F64 = (c[hi] - c[lo]) / (hi - lo).reshape(-1, *([1] * (x.ndim - 1)))
    return out


def kinetic_features(win: F32, fps: float, joints: Sequence[int] = FEATURE_JOINTS) -> F64:
    """``(3 J,)`` kinetic features of one window: per joint ``<v_x^2>``, ``<v_y^2>``, ``<|a|>``."""
    p = win[:, list(joints), :2].astype(np.float64)
    v = _smooth(np.diff(p, axis=0) * fps)  # (W-1, J, 2) torso/s
    a = _smooth(np.diff(v, axis=0) * fps)  # (W-2, J, 2) torso/s^2
    feats = np.stack(
        [(v[..., 0] ** 2).mean(0), (v[..., 1] ** 2).mean(0), np.linalg.norm(a, axis=-1).mean(0)], -1
    )
    out: F64 = feats.reshape(-1)
    return out


def _angle(a: F64, b: F64, c: F64) -> F64:
    """Angle at ``b`` of the triangle a-b-c, degrees, ``(W,)``."""
    u, w = a - b, c - b
    cos = (u * w).sum(-1) / np.maximum(np.linalg.norm(u, axis=-1) * np.linalg.norm(w, axis=-1), 1e-9)
    out: F64 = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return out


_Feature = Callable[[F64, float], npt.NDArray[np.bool_]]


def _speed(p: F64, j: int, fps: float) -> F64:
    v = np.zeros(p.shape[0])
    v[1:] = np.linalg.norm(np.diff(p[:, j], axis=0), axis=-1) * fps
    return v


#: The geometric (boolean, per frame) features: name -> (needed joints, test on ``(W, 18, 2)``).
GEOMETRIC: Final[dict[str, tuple[tuple[int, ...], _Feature]]] = {
    "r_wrist_above_head": ((R_WRIST, NOSE), lambda p, f: p[:, R_WRIST, 1] > p[:, NOSE, 1]),
    "l_wrist_above_head": ((L_WRIST, NOSE), lambda p, f: p[:, L_WRIST, 1] > p[:, NOSE, 1]),
    "r_wrist_above_shoulder": ((R_WRIST, R_SHOULDER), lambda p, f: p[:, R_WRIST, 1] > p[:, R_SHOULDER, 1]),
    "l_wrist_above_shoulder": ((L_WRIST, L_SHOULDER), lambda p, f: p[:, L_WRIST, 1] > p[:, L_SHOULDER, 1]),
    "r_wrist_below_hip": ((R_WRIST, R_HIP), lambda p, f: p[:, R_WRIST, 1] < p[:, R_HIP, 1]),
    "l_wrist_below_hip": ((L_WRIST, L_HIP), lambda p, f: p[:, L_WRIST, 1] < p[:, L_HIP, 1]),
    "r_elbow_above_shoulder": ((R_ELBOW, R_SHOULDER), lambda p, f: p[:, R_ELBOW, 1] > p[:, R_SHOULDER, 1]),
    "l_elbow_above_shoulder": ((L_ELBOW, L_SHOULDER), lambda p, f: p[:, L_ELBOW, 1] > p[:, L_SHOULDER, 1]),
    "r_elbow_bent": (
        (R_SHOULDER, R_ELBOW, R_WRIST),
        lambda p, f: _angle(p[:, R_SHOULDER], p[:, R_ELBOW], p[:, R_WRIST]) < 110.0,
    ),
    "l_elbow_bent": (
        (L_SHOULDER, L_ELBOW, L_WRIST),
        lambda p, f: _angle(p[:, L_SHOULDER], p[:, L_ELBOW], p[:, L_WRIST]) < 110.0,
    ),
    "r_arm_straight": (
        (R_SHOULDER, R_ELBOW, R_WRIST),
        lambda p, f: _angle(p[:, R_SHOULDER], p[:, R_ELBOW], p[:, R_WRIST]) > 160.0,
    ),
    "l_arm_straight": (
        (L_SHOULDER, L_ELBOW, L_WRIST),
        lambda p, f: _angle(p[:, L_SHOULDER], p[:, L_ELBOW], p[:, L_WRIST]) > 160.0,
    ),
    "wrists_crossed": (
        (R_WRIST, L_WRIST, R_SHOULDER, L_SHOULDER),
        lambda p, f: (
            np.sign(p[:, R_WRIST, 0] - p[:, L_WRIST, 0]) != np.sign(p[:, R_SHOULDER, 0] - p[:, L_SHOULDER, 0])
        ),
    ),
    "hands_together": (
        (R_WRIST, L_WRIST),
        lambda p, f: np.linalg.norm(p[:, R_WRIST] - p[:, L_WRIST], axis=-1) < 0.3,
    ),
    "r_arm_out": ((R_WRIST, R_SHOULDER), lambda p, f: np.abs(p[:, R_WRIST, 0] - p[:, R_SHOULDER, 0]) > 0.8),
    "l_arm_out": ((L_WRIST, L_SHOULDER), lambda p, f: np.abs(p[:, L_WRIST, 0] - p[:, L_SHOULDER, 0]) > 0.8),
    "r_wrist_fast": ((R_WRIST,), lambda p, f: _speed(p, R_WRIST, f) > 2.0),
    "l_wrist_fast": ((L_WRIST,), lambda p, f: _speed(p, L_WRIST, f) > 2.0),
    "torso_lean": ((R_HIP, L_HIP), lambda p, f: np.abs(0.5 * (p[:, R_HIP, 0] + p[:, L_HIP, 0])) > 0.15),
    "head_off_axis": ((NOSE,), lambda p, f: np.abs(p[:, NOSE, 0]) > 0.15),
}


def geometric_names(joints: Sequence[int]) -> list[str]:
    """The geometric features computable from ``joints`` (the neck is always there: the origin)."""
    have = set(joints) | {NECK}
    return [n for n, (need, _) in GEOMETRIC.items() if set(need) <= have]


def geometric_features(win: F32, fps: float, names: Sequence[str]) -> F64:
    """``(G,)`` fraction of frames of one window in which each named feature holds."""
    p = win[..., :2].astype(np.float64)
    return np.array([GEOMETRIC[n][1](p, fps).mean() for n in names], dtype=np.float64)


def _cov(x: F64) -> F64:
    """Sample covariance ``(F, F)``; zero for a single sample (nothing to estimate a spread from)."""
    if len(x) < 2:
        return np.zeros((x.shape[1], x.shape[1]))
    out: F64 = np.atleast_2d(np.cov(x, rowvar=False))
    return out


def frechet_distance(gen: F64, real: F64, *, ref: F64 | None = None) -> float:
    """FID between feature sets ``(n_g, F)`` and ``(n_r, F)``, z-scored with ``ref``'s (default
    ``real``'s) per-feature mean and std."""
    from scipy import linalg

    r = real if ref is None else ref
    mu, sd = r.mean(0), r.std(0)
    sd = np.where(sd > 1e-9, sd, 1.0)
    g, rr = (gen - mu) / sd, (real - mu) / sd
    mu_g, mu_r = g.mean(0), rr.mean(0)
    eye = np.eye(g.shape[1]) * 1e-6
    cov_g = _cov(g) + eye
    cov_r = _cov(rr) + eye
    covmean = linalg.sqrtm(cov_g @ cov_r)
    covmean = np.real(covmean)
    d = float(((mu_g - mu_r) ** 2).sum() + np.trace(cov_g + cov_r - 2.0 * covmean))
    return max(d, 0.0)


def diversity(feats: F64, *, ref: F64) -> float:
    """Mean pairwise Euclidean distance of ``feats (n, F)`` z-scored with ``ref``'s mean and std."""
    mu, sd = ref.mean(0), ref.std(0)
    sd = np.where(sd > 1e-9, sd, 1.0)
    z = (feats - mu) / sd
    n = len(z)
    if n < 2:
        return 0.0
    d = np.sqrt(((z[:, None, :] - z[None, :, :]) ** 2).sum(-1))
    return float(d.sum() / (n * (n - 1)))


def jerk(win: F32, fps: float, joints: Sequence[int] = FEATURE_JOINTS) -> float:
    """Mean magnitude of the third time derivative of position, torso lengths / s^3."""
    p = win[:, list(joints), :2].astype(np.float64)
    if len(p) < 4:
        return 0.0
    j = np.diff(p, n=3, axis=0) * fps**3
    return float(np.linalg.norm(j, axis=-1).mean())


def bone_consistency(win: F32, joints: Sequence[int]) -> float:
    """Mean coefficient of variation (std / mean) of upper-body bone lengths over one window."""
    have = set(joints) | {NECK}
    cvs = []
    for a, b in UPPER_BODY_BONES:
        if a in have and b in have:
            length = np.linalg.norm(win[:, a, :2].astype(np.float64) - win[:, b, :2], axis=-1)
            m = length.mean()
            if m > 1e-6:
                cvs.append(length.std() / m)
    return float(np.mean(cvs)) if cvs else 0.0


def speed_profile(kp: F32, fps: float, joints: Sequence[int], block_s: float) -> F64:
    """Mean joint speed (torso lengths / s) of every whole block of ``block_s`` seconds, ``(B,)``."""
    p = kp[:, list(joints), :2].astype(np.float64)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=-1).mean(-1) * fps  # (T-1,)
    n = max(1, round(block_s * fps))
    blocks = len(speed) // n
    out: F64 = speed[: blocks * n].reshape(blocks, n).mean(-1)
    return out


def repetition(kp: F32, fps: float, joints: Sequence[int], *, window_s: float = 4.0, hop_s: float = 1.0,
               rate: float = 10.0) -> F64:  # fmt: skip
    """For each window of ``window_s`` (every ``hop_s``), the distance to the closest *earlier*
    window that does not overlap it: RMS over joints and frames of the position difference, torso
    lengths, on the poses subsampled to ``rate`` frames/s. ``(W,)``, ``inf`` for windows that have no
    earlier partner. A phrase repeated exactly scores 0; the real data's figures set the scale."""
    step = max(1, round(fps / rate))
    p = kp[::step][:, list(joints), :2].astype(np.float64)
    wlen = max(2, round(window_s * fps / step))
    hop = max(1, round(hop_s * fps / step))
    starts = np.arange(0, len(p) - wlen + 1, hop)
    if len(starts) == 0:
        return np.zeros(0)
    w = np.stack([p[s : s + wlen].reshape(-1) for s in starts])  # (W, wlen * J * 2)
    sq = (w * w).sum(-1)
    d2 = np.maximum(sq[:, None] + sq[None, :] - 2.0 * (w @ w.T), 0.0) / (wlen * len(joints))
    earlier = starts[None, :] + wlen <= starts[:, None]  # j ends before i starts
    d2 = np.where(earlier, d2, np.inf)
    out: F64 = np.sqrt(d2.min(axis=1))
    return out


def bone_profile(
    kp: F32, fps: float, block_s: float, joints: Sequence[int]
) -> tuple[list[tuple[int, int]], F64]:
    """The upper-body bones between ``joints`` (and the neck) and their mean 2-D length in every
    whole block of ``block_s`` seconds: ``(bones, (B, bones))`` torso lengths."""
    have = set(joints) | {NECK}
    bones = [(a, b) for a, b in UPPER_BODY_BONES if a in have and b in have]
    n = max(1, round(block_s * fps))
    blocks = kp.shape[0] // n
    xy = kp[: blocks * n, :, :2].astype(np.float64)
    lengths = np.stack([np.linalg.norm(xy[:, a] - xy[:, b], axis=-1) for a, b in bones], axis=-1)
    out: F64 = lengths.reshape(blocks, n, len(bones)).mean(1)
    return bones, out


@dataclass(frozen=True)
class Accuracy:
    """Next-frame accuracy (PCK@``ACC_RADIUS``) of a model and of copying the last frame."""

    model: float
    copy_last: float
    frames: int


def next_frame_accuracy(
    pred: F32, true: F32, valid: npt.NDArray[np.bool_], joints: Sequence[int] = FEATURE_JOINTS
) -> Accuracy:
    """Share of predicted keypoints within :data:`ACC_RADIUS` of the truth on the ``valid`` frames.

    Args:
        pred: ``(T, 18, 3)`` one-step-ahead predictions (frame t predicted from frames < t).
        true: ``(T, 18, 3)`` the real frames.
        valid: ``(T,)`` frames that have a prediction (frame 0 never does).
    """
    js = list(joints)
    ok = valid.copy()
    ok[0] = False
    if not ok.any():
        return Accuracy(0.0, 0.0, 0)
    t = true[ok][:, js, :2]
    hit = np.linalg.norm(pred[ok][:, js, :2] - t, axis=-1) < ACC_RADIUS
    prev = true[np.flatnonzero(ok) - 1][:, js, :2]
    hit_copy = np.linalg.norm(prev - t, axis=-1) < ACC_RADIUS
    return Accuracy(float(hit.mean()), float(hit_copy.mean()), int(ok.sum()))
