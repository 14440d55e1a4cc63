"""Smooth joins: a quintic offset that carries one part's end into the next part's motion.

At a join the next part starts where it starts, which is rarely where the previous one ended.
Rather than cross-fading two motions (which slurs both), the next part is *offset*: at its first
frame by the gap (the previous part's end, extrapolated one frame, minus its own start) and the
velocity mismatch, decaying to zero over ``frames`` along a quintic with zero acceleration at
the join and zero offset, velocity and acceleration at its end (the minimum-jerk profile when the
velocities agree). The result is C1 at the join and leaves the part untouched after the window.
The same code joins keypoints (``(T, 18, 2)``) and joint angles (``(T, J)``).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robodance._types import F64

__all__ = ["blend_join", "quintic_offset"]


def quintic_offset(frames: int, gap: F64, velocity: F64) -> F64:
    """(frames, ...) offsets: ``gap`` at frame 0 with slope ``velocity`` per frame, 0 at ``frames``."""
    s = (np.arange(frames, dtype=np.float64) / max(frames, 1)).reshape(-1, *([1] * np.ndim(gap)))
    s3 = s**3
    h0 = 1.0 - 10.0 * s3 + 15.0 * s3 * s - 6.0 * s3 * s * s
    h1 = s - 6.0 * s3 + 8.0 * s3 * s - 3.0 * s3 * s * s
    out: F64 = h0 * gap + h1 * (velocity * frames)
    return out


def blend_join(before: F64, after: F64, frames: int, mask: npt.NDArray[np.bool_] | None = None) -> F64:
    """``after`` offset so that it continues ``before`` smoothly (see the module docstring).

    Args:
        before: (>= 1, ...) the previous part (its last two frames are used).
        after: (T, ...) the next part.
        frames: Blend window, frames (clipped to ``T``); 0 returns ``after`` unchanged.
        mask: Broadcastable to ``after[0]``: where False, no offset (e.g. keypoints missing in
            either part).

    Returns:
        (T, ...) float64.
    """
    after = np.asarray(after, dtype=np.float64)
    before = np.asarray(before, dtype=np.float64)
    n = min(int(frames), len(after))
    if n <= 0 or len(before) == 0 or len(after) == 0:
        return after.copy()
    v_before = before[-1] - before[-2] if len(before) >= 2 else np.zeros_like(before[-1])
    v_after = after[1] - after[0] if len(after) >= 2 else np.zeros_like(after[0])
    gap = before[-1] + v_before - after[0]
    vel = v_before - v_after
    if mask is not None:
        gap = np.where(mask, gap, 0.0)
        vel = np.where(mask, vel, 0.0)
    out = after.copy()
    out[:n] += quintic_offset(n, gap, vel)
    return out
