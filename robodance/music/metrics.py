"""Beat alignment score (BAS) between a dance and music beats, as Bailando and AIST++ compute it.

Bailando (Li et al., CVPR 2022; ``utils/beat_align_score.py`` in its repository) defines:

1. *Motion beats*: local minima of the kinetic velocity, the mean over joints of each joint's
   speed, after a Gaussian filter of σ = 5 frames at 60 fps. A minimum of speed is where a
   stroke lands: the moment a movement "hits" a pose and turns.
2. *Music beats*: the beat times of the track (librosa's beat tracker there).
3. ``BAS = 1/|B| Σ_{b ∈ B} exp(-min_m (m - b)² / (2 σ²))`` over the music beats ``B``, with
   ``σ² = 9`` frames² at 60 fps, i.e. σ = 3 frames = 50 ms.

Our choices, all in seconds so that the score does not depend on the frame rate:

* Both σ are kept in time: the smoothing is σ = 5/60 s (2.5 frames at 30 fps) and the score's σ is
  3/60 s = 50 ms, i.e. "σ = 3 frames at 60 fps, scaled to our fps".
* We average over *music* beats, as Bailando's code does (FACT's paper text averages over motion
  beats instead); extra motion beats between music beats cost nothing, a music beat with no stroke
  near it costs 1/|B|.
* Speed uses central differences (``np.gradient``), so speed sample ``k`` sits at frame ``k``;
  Bailando's forward difference puts it half a frame late. Keypoints with confidence 0 are left
  out of the mean (2-D data has missing points; Bailando's 3-D SMPL joints never are).
* Music beats outside the dance's time span are not counted.
* Minima are strict (``scipy.signal.argrelextrema(np.less)``), as in Bailando.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
import numpy.typing as npt

from robodance._types import F64
from robodance.pose.sequence import PoseSequence

__all__ = [
    "BAS_SIGMA",
    "BEAT_WINDOW",
    "SPEED_SIGMA",
    "beat_alignment_score",
    "beat_f_measure",
    "dance_bas",
    "joint_speed",
    "match_beats",
    "motion_beats",
    "sam_accuracy",
    "smoothed_speed",
]


#: Tolerance of a detected beat, s: mir_eval's default F-measure window.
BEAT_WINDOW: Final[float] = 0.070
#: Beats before this time (s) are not scored, as mir_eval's ``trim_beats`` does.
BEAT_SKIP: Final[float] = 5.0

#: σ of the BAS kernel, s: 3 frames at 60 fps (Bailando).
BAS_SIGMA: Final[float] = 3.0 / 60.0
#: σ of the Gaussian filter on the kinetic velocity, s: 5 frames at 60 fps (Bailando).
SPEED_SIGMA: Final[float] = 5.0 / 60.0


def joint_speed(xy: npt.ArrayLike, fps: float, confidence: npt.ArrayLike | None = None) -> F64:
    """Mean joint speed per frame.

    Args:
        xy: (T, K, D) positions (D = 2 or 3), any unit (px, torso lengths, m).
        fps: Frames per second.
        confidence: Optional (T, K); keypoints with confidence 0 are missing.

    Returns:
        (T,) float64 speed in units/s: the mean over keypoints seen in the frame and both its
        neighbours of ``|central difference| * fps``; 0 where no keypoint is seen.
    """
    p = np.asarray(xy, dtype=np.float64)
    if p.ndim != 3:
        raise ValueError(f"positions must have shape (T, K, D), got {p.shape}")
    if p.shape[0] < 2:
        return np.zeros(p.shape[0])
    seen = np.ones(p.shape[:2], dtype=bool) if confidence is None else np.asarray(confidence) > 0
    speed = np.linalg.norm(np.gradient(p, axis=0), axis=-1) * fps  # (T, K)
    # A point missing in a neighbouring frame gives a bogus difference: leave it out there.
    ok = seen.copy()
    ok[1:] &= seen[:-1]
    ok[:-1] &= seen[1:]
    n = ok.sum(axis=1)
    total = np.where(ok, speed, 0.0).sum(axis=1)
    return np.asarray(np.where(n > 0, total / np.maximum(n, 1), 0.0))


def smoothed_speed(
    xy: npt.ArrayLike, fps: float, confidence: npt.ArrayLike | None = None, *, sigma: float = SPEED_SIGMA
) -> F64:
    """:func:`joint_speed` after a Gaussian filter of ``sigma`` s; (T,) float64."""
    from scipy.ndimage import gaussian_filter1d

    speed = joint_speed(xy, fps, confidence)
    if speed.shape[0] < 3 or sigma <= 0:
        return speed
    return np.asarray(gaussian_filter1d(speed, sigma * fps, mode="nearest"))


def motion_beats(
    xy: npt.ArrayLike, fps: float, confidence: npt.ArrayLike | None = None, *, sigma: float = SPEED_SIGMA
) -> F64:
    """Motion beats: times (s) of the strict local minima of the smoothed speed; (M,) float64."""
    from scipy.signal import argrelextrema

    s = smoothed_speed(xy, fps, confidence, sigma=sigma)
    if s.shape[0] < 3:
        return np.zeros(0)
    (idx,) = argrelextrema(s, np.less)
    return np.asarray(idx, dtype=np.float64) / fps


def beat_alignment_score(
    motion: Sequence[float] | F64,
    music: Sequence[float] | F64,
    *,
    sigma: float = BAS_SIGMA,
    span: tuple[float, float] | None = None,
) -> float:
    """BAS of motion beats against music beats (module doc), in [0, 1].

    Args:
        motion: Motion beat times, s.
        music: Music beat times, s.
        sigma: Kernel width, s.
        span: Only music beats in [start, end] count (default: all).

    Returns:
        The mean over music beats of ``exp(-d² / 2σ²)``, ``d`` the distance to the nearest motion
        beat; 0 when there is no motion beat; NaN when no music beat is in the span.
    """
    m = np.sort(np.asarray(motion, dtype=np.float64))
    b = np.asarray(music, dtype=np.float64)
    if span is not None:
        b = b[(b >= span[0]) & (b <= span[1])]
    if b.size == 0:
        return float("nan")
    if m.size == 0:
        return 0.0
    i = np.clip(np.searchsorted(m, b), 1, max(1, m.size - 1))
    d = np.minimum(np.abs(b - m[i - 1]), np.abs(b - m[np.minimum(i, m.size - 1)]))
    return float(np.mean(np.exp(-(d**2) / (2 * sigma**2))))


def dance_bas(poses: PoseSequence, music_beats: Sequence[float] | F64, *, sigma: float = BAS_SIGMA) -> float:
    """BAS of a pose sequence against music beats, counting beats within the dance's span."""
    mb = motion_beats(poses.xy, poses.fps, poses.confidence)
    return beat_alignment_score(mb, music_beats, sigma=sigma, span=(0.0, poses.duration))


# -- beat tracking accuracy (mir_eval's definitions, written here: mir_eval is not a dependency) --


def match_beats(reference: Sequence[float] | F64, estimated: Sequence[float] | F64, *,
                window: float = BEAT_WINDOW) -> list[tuple[int, int]]:  # fmt: skip
    """A maximum one-to-one matching of estimated to reference beats within ``window`` s:
    ``[(i_ref, j_est), ...]``.

    Both sequences are increasing and their beats closer together than two windows is rare, so
    the greedy matching by distance is maximal (mir_eval uses a bipartite matching; on beat
    sequences with gaps over 2 x 70 ms the two agree).
    """
    r = np.asarray(reference, dtype=np.float64)
    e = np.asarray(estimated, dtype=np.float64)
    if r.size == 0 or e.size == 0:
        return []
    d = np.abs(r[:, None] - e[None, :])
    ii, jj = np.nonzero(d <= window)
    order = np.argsort(d[ii, jj], kind="stable")
    used_r: set[int] = set()
    used_e: set[int] = set()
    pairs = []
    for k in order:
        i, j = int(ii[k]), int(jj[k])
        if i not in used_r and j not in used_e:
            used_r.add(i)
            used_e.add(j)
            pairs.append((i, j))
    return sorted(pairs)


def beat_f_measure(reference: Sequence[float] | F64, estimated: Sequence[float] | F64, *,
                   window: float = BEAT_WINDOW, skip: float = BEAT_SKIP) -> float:  # fmt: skip
    """mir_eval's beat F-measure: beats before ``skip`` s are left out of both; a detected beat
    within ``window`` s of a true one (each used once) is a hit; F = 2PR / (P + R). 0 when either
    side is empty (mir_eval's convention), except both empty: 1."""
    r = np.asarray(reference, dtype=np.float64)
    e = np.asarray(estimated, dtype=np.float64)
    r, e = r[r >= skip], e[e >= skip]
    if r.size == 0 and e.size == 0:
        return 1.0
    if r.size == 0 or e.size == 0:
        return 0.0
    hits = len(match_beats(r, e, window=window))
    p, rec = hits / e.size, hits / r.size
    return 0.0 if hits == 0 else 2 * p * rec / (p + rec)


def sam_accuracy(reference: Sequence[float] | F64, estimated_beats: Sequence[float] | F64,
                 estimated_sams: Sequence[float] | F64, *, window: float = BEAT_WINDOW,
                 skip: float = BEAT_SKIP) -> float:  # fmt: skip
    """Share of the true sams (after ``skip`` s) that the tracker has as a sam: a detected sam
    within ``window`` s. (A sam on the right beat but in a grid shifted by an anga is a miss.)"""
    r = np.asarray(reference, dtype=np.float64)
    r = r[r >= skip]
    s = np.asarray(estimated_sams, dtype=np.float64)
    if r.size == 0:
        return float("nan")
    if s.size == 0:
        return 0.0
    d = np.abs(r[:, None] - s[None, :]).min(axis=1)
    return float(np.mean(d <= window))
