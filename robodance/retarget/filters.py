"""Signal conditioning for retargeting: gap filling, the One-Euro filter, servo motion limits.

* :func:`fill_gaps`: short gaps are interpolated, long ones hold the last good value.
* :func:`one_euro` / :func:`one_euro_zero_phase`: the One-Euro filter of
  :mod:`robodance.pose.signal` (the one home of it and of gap interpolation), per channel.
  Offline we run it forward and then backward, which cancels most of its lag.
* :func:`limit_motion`: joint trajectories that respect a speed and an acceleration limit at the
  frame rate, so that a finite-difference check of the output passes; :func:`motion_bounds` is
  its tracker for one frame (:mod:`robodance.retarget.motion` runs it with torque and clearance
  added).

All functions are pure numpy and work on ``(T, D)`` float64 arrays, one column per channel.
"""

from __future__ import annotations

import numpy as np

from robodance._types import F64, Bool
from robodance.pose.signal import interpolate_short_gaps, last_good, one_euro

__all__ = ["fill_gaps", "limit_motion", "motion_bounds", "one_euro", "one_euro_zero_phase", "stop_speed"]


def fill_gaps(values: F64, valid: Bool, max_gap: int) -> tuple[F64, Bool]:
    """Fill missing samples of each channel.

    Args:
        values: (T, D) samples; rows where ``valid`` is False are ignored.
        valid: (T,) or (T, D) bool, which samples are good.
        max_gap: Gaps of at most this many frames are linearly interpolated; longer gaps hold
            the last good value (before the first good sample: the first good value).

    Returns:
        ``(filled, usable)``: (T, D) filled values and (T, D) bool, False only for channels
        that have no good sample at all (their values are left as given).
    """
    x = np.array(values, dtype=np.float64, copy=True)
    t_count, d_count = x.shape
    ok = np.broadcast_to(np.asarray(valid, dtype=bool).reshape(t_count, -1), (t_count, d_count))
    usable = np.zeros((t_count, d_count), dtype=bool)
    for d in range(d_count):
        good = np.flatnonzero(ok[:, d])
        if good.size == 0:
            continue
        usable[:, d] = True
        interp, short = interpolate_short_gaps(x[:, d : d + 1], ok[:, d], max_gap)
        last = last_good(ok[:, d])
        held = np.where(last >= 0, x[np.maximum(last, 0), d], x[good[0], d])
        x[:, d] = np.where(ok[:, d], x[:, d], np.where(short, interp[:, 0], held))
    return x, usable


def one_euro_zero_phase(x: F64, fps: float, *, min_cutoff: float, beta: float, d_cutoff: float = 1.0) -> F64:
    """:func:`one_euro` forward, then backward over its output: for offline use, far less lag."""
    fwd = one_euro(x, fps, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff)
    return one_euro(fwd[::-1], fps, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff)[::-1].copy()


def stop_speed(dist: F64, amax: F64, dt: float) -> F64:
    """Fastest speed from which braking by ``amax·dt`` per frame stops within ``dist`` (≥ 0).

    Braking from ``v`` covers ``dt·(v + (v − a·dt) + …)``, which ``S(v) = v²/(2a) + v·dt/2``
    underestimates by at most ``a·dt²/8``. ``S`` has the exact recursion ``S(v − a·dt) = S(v) − v·dt``,
    so a speed with ``S(v) ≤ d − a·dt²/8`` keeps that true at every later frame while braking:
    the discrete tracker never overshoots (the continuous ``sqrt(2·a·d)`` does).
    """
    h = 0.5 * amax * dt
    room = np.maximum(dist - 0.125 * amax * dt * dt, 0.0)
    return np.asarray(np.sqrt(h * h + 2.0 * amax * room) - h)


def motion_bounds(cur: F64, v: F64, target: F64, target_prev: F64, dt: float, vmax: F64, amax: F64,
                  lo: F64, hi: F64) -> tuple[F64, F64, F64]:  # fmt: skip
    """One frame of :func:`limit_motion`'s tracker: the speed it wants and the speeds it may take.

    Args:
        cur: (J,) position at the last output frame, rad.
        v: (J,) speed of the last output segment, rad/s (0 before the first).
        target: (J,) the target at the frame being made, rad.
        target_prev: (J,) the target at the last frame, rad.
        dt: Frame period, s.
        vmax, amax: (J,) speed (rad/s) and acceleration (rad/s²) limits.
        lo, hi: (J,) position limits, rad (``-inf``/``inf`` for none).

    Returns:
        ``(want, v_lo, v_hi)``, each (J,) rad/s: the target's own speed plus a catch-up speed
        toward it from which it can still stop there, and the interval of next-segment speeds
        that keeps ``|v| ≤ vmax``, ``|Δv| ≤ amax·dt`` and a stop before each position limit.
        The interval is never empty: where braking for a position limit needs more than
        ``amax·dt`` (only when ``cur`` started too fast), it shrinks to the braking speed.
    """
    lag = target_prev - cur  # how far behind the target we are
    # Catch up no faster than we can stop at the target; the last ``amax·dt²/8`` that this leaves
    # (stop_speed's discretisation slack) is closed in one step when that step can be undone.
    reach = np.maximum(stop_speed(np.abs(lag), amax, dt), np.minimum(np.abs(lag) / dt, amax * dt))
    want = (target - target_prev) / dt + np.clip(lag / dt, -reach, reach)
    dv = amax * dt
    v_lo = np.maximum(-vmax, v - dv)
    v_hi = np.minimum(vmax, v + dv)
    # Never faster toward a position limit than we can stop before it.
    p_lo, p_hi = -stop_speed(cur - lo, amax, dt), stop_speed(hi - cur, amax, dt)
    both_lo, both_hi = np.maximum(v_lo, p_lo), np.minimum(v_hi, p_hi)
    empty = both_lo > both_hi
    if np.any(empty):
        point = np.clip(np.clip(want, v_lo, v_hi), p_lo, p_hi)
        both_lo = np.where(empty, point, both_lo)
        both_hi = np.where(empty, point, both_hi)
    return want, both_lo, both_hi


def limit_motion(q: F64, fps: float, max_speed: F64, max_accel: F64,
                 lower: F64 | None = None, upper: F64 | None = None) -> F64:  # fmt: skip
    """Follow ``q`` as closely as a joint with bounded speed and acceleration can.

    Per joint a second-order tracker (:func:`motion_bounds`). Each frame it wants the target's
    own speed plus a catch-up speed toward the target that still lets it stop there (so a step
    is approached without overshoot); it then caps that at ``max_speed``, changes speed by at
    most ``max_accel / fps`` per frame, and never moves faster toward a position limit than it
    can stop before it. The output therefore satisfies, with frame differences at ``fps``:
    ``|Δq|·fps ≤ max_speed`` and ``|Δ²q|·fps² ≤ max_accel`` at every frame (speed is 0 before
    the first frame), and stays within ``[lower, upper]`` when ``q`` does. An input that
    already respects the speed and acceleration limits is returned unchanged.

    Args:
        q: (T, J) joint angles, rad.
        fps: Frame rate, Hz.
        max_speed: (J,) rad/s.
        max_accel: (J,) rad/s².
        lower: Optional (J,) position limits, rad.
        upper: Optional (J,) position limits, rad.

    Returns:
        (T, J) limited joint angles, rad.
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[0] == 0:
        return q.copy()
    dt = 1.0 / fps
    vmax = np.asarray(max_speed, dtype=np.float64)
    amax = np.asarray(max_accel, dtype=np.float64)
    lo = np.full(q.shape[1], -np.inf) if lower is None else np.asarray(lower, dtype=np.float64)
    hi = np.full(q.shape[1], np.inf) if upper is None else np.asarray(upper, dtype=np.float64)
    out = np.empty_like(q)
    out[0] = q[0]
    v = np.zeros(q.shape[1])
    for t in range(1, q.shape[0]):
        want, v_lo, v_hi = motion_bounds(out[t - 1], v, q[t], q[t - 1], dt, vmax, amax, lo, hi)
        v = np.clip(want, v_lo, v_hi)
        out[t] = out[t - 1] + v * dt
    return out
