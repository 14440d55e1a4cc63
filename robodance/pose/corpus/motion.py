"""Keyframed joint-angle tracks on a beat grid, and the impulses (stamps, jumps) added on top.

An adavu is a sequence of poses *reached on strokes*. Between two held poses the value travels
along a minimum-jerk path (Flash & Hogan 1985, *J. Neurosci.* 5(7): zero velocity and
acceleration at both ends), which is how a trained dancer "hits" a position on the beat and holds
it. Circular sweeps (visharu) instead pass through their keys without stopping (``flow``): the
velocity at such a key is the Catmull-Rom estimate from its neighbours. Both cases are the same
quintic Hermite segment with zero end accelerations, so a track is C1 everywhere and C2 at the
knots.

Everything is vectorised over frames: one ``searchsorted`` per track, no Python loop over time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from robodance._types import F64

__all__ = ["GRAVITY", "AutoDuration", "Key", "jump_lift", "render_track", "stamp_dip"]


#: m/s², for ballistic jumps.
GRAVITY: Final[float] = 9.81


@dataclass(frozen=True)
class Key:
    """A value reached at a time.

    Attributes:
        t: Time (s) at which ``value`` is reached.
        value: Channel value (rad or m).
        dur: Length (s) of the move that ends at ``t`` (the value holds before it), clipped to the
            time since the previous key; None: the track's automatic duration (see
            :func:`render_track`).
        flow: Pass through this key without stopping (Catmull-Rom velocity); ``dur`` is ignored.
    """

    t: float
    value: float
    dur: float | None = None
    flow: bool = False


#: Automatic move duration: (fraction of the gap since the previous key, shortest s, longest s).
AutoDuration = tuple[float, float, float]


def _knots(
    keys: Sequence[Key], initial: float, t_start: float, auto: AutoDuration, vmax: float
) -> tuple[F64, F64, F64]:
    """Hermite knots (times, values, velocities; NaN velocity = Catmull-Rom) for a key list."""
    ts: list[float] = [t_start]
    vs: list[float] = [initial]
    ms: list[float] = [0.0]
    for k in sorted(keys, key=lambda k: k.t):
        last_t = ts[-1]
        if k.t <= last_t + 1e-9:
            # Two keys at one instant: the later one wins (keeps the knot times strictly rising).
            vs[-1] = k.value
            ms[-1] = np.nan if k.flow else 0.0
            continue
        gap = k.t - last_t
        # A body part cannot move faster than vmax on average: when the key comes too soon,
        # the move gets only as far as it can (fast sequences make smaller movements).
        step = k.value - vs[-1]
        reach = vmax * gap
        value = k.value if abs(step) <= reach else vs[-1] + math.copysign(reach, step)
        if k.flow:
            ts.append(k.t)
            vs.append(value)
            ms.append(np.nan)
            continue
        dur = k.dur if k.dur is not None else min(max(auto[0] * gap, auto[1]), auto[2])
        dur = max(dur, abs(value - vs[-1]) / vmax)
        t0 = k.t - max(dur, 1e-3)
        if t0 > last_t + 1e-6:
            ts.append(t0)  # hold until the move starts
            vs.append(vs[-1])
            ms.append(0.0)
        ts.append(k.t)
        vs.append(value)
        ms.append(0.0)
    t = np.asarray(ts)
    v = np.asarray(vs)
    m = np.asarray(ms)
    nan = np.isnan(m)
    if nan.any():
        # Catmull-Rom: the slope of the chord between the neighbours (one-sided at the ends).
        prev = np.r_[0, np.arange(len(t) - 1)]
        nxt = np.r_[np.arange(1, len(t)), len(t) - 1]
        span = t[nxt] - t[prev]
        slope = np.where(span > 0, (v[nxt] - v[prev]) / np.where(span > 0, span, 1.0), 0.0)
        m = np.where(nan, slope, m)
    return t, v, m


def render_track(
    keys: Sequence[Key],
    times: F64,
    initial: float,
    auto: AutoDuration = (0.6, 0.1, 0.45),
    vmax: float = math.inf,
) -> F64:
    """Sample a keyed channel at ``times``.

    Args:
        keys: The keys, any order (equal times: the later in the list wins).
        times: (T,) s, rising.
        initial: Value before the first key.
        auto: Duration of keys whose ``dur`` is None: ``clip(auto[0] · gap, auto[1], auto[2])``
            where ``gap`` is the time since the previous key (and never more than the gap).
        vmax: Largest mean speed of a move (units/s): a move lasts at least ``|Δ| / vmax``, and
            one that cannot fit before its key stops short (``|Δ| <= vmax · gap``).

    Returns:
        (T,) float64 channel values.
    """
    if not keys:
        return np.full(times.shape, initial, dtype=np.float64)
    t, v, m = _knots(keys, initial, float(min(times[0], min(k.t for k in keys))) - 1.0, auto, vmax)
    if len(t) == 1:
        return np.full(times.shape, v[0], dtype=np.float64)
    i = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 2)
    h = t[i + 1] - t[i]
    s = np.clip((times - t[i]) / h, 0.0, 1.0)
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    # Quintic Hermite basis with zero second derivatives at both ends; with zero velocities it
    # is the minimum-jerk profile 10s³ - 15s⁴ + 6s⁵.
    h5 = 10 * s3 - 15 * s4 + 6 * s5
    h1 = s - 6 * s3 + 8 * s4 - 3 * s5
    h2 = -4 * s3 + 7 * s4 - 3 * s5
    out: F64 = v[i] + (v[i + 1] - v[i]) * h5 + h * (h1 * m[i] + h2 * m[i + 1])
    return out


def stamp_dip(times: F64, onsets: F64, depth: F64, tau: float = 0.09) -> F64:
    """Vertical recoil of the body after foot strikes (negative metres).

    Each strike at ``onsets[j]`` adds ``-depth[j] · (u/τ) · e^(1 - u/τ)`` for ``u = t - onset >= 0``:
    a dip that peaks ``τ`` s after the impact (the knees absorbing it) and decays within ~5 τ.

    Args:
        times: (T,) s. onsets: (E,) s. depth: (E,) m. tau: s.

    Returns:
        (T,) float64 m.
    """
    out = np.zeros_like(times)
    if len(onsets) == 0:
        return out
    order = np.argsort(onsets)
    on = np.asarray(onsets, dtype=np.float64)[order]
    dp = np.asarray(depth, dtype=np.float64)[order]
    # The last three strikes before each frame are enough: 5 τ (0.45 s) outlasts the shortest
    # stroke (0.15 s) by at most two more strikes.
    j = np.searchsorted(on, times, side="right") - 1
    for back in (0, 1, 2):
        k = j - back
        ok = k >= 0
        kk = np.where(ok, k, 0)
        u = np.where(ok, (times - on[kk]) / tau, 50.0)  # 50 τ: the dip is gone
        out -= np.where(ok, dp[kk] * u * np.exp(1.0 - u), 0.0)
    return out


def jump_lift(times: F64, landings: F64, airtime: F64) -> F64:
    """Ballistic flight of the pelvis for jumps landing at ``landings`` (metres above stance).

    A jump of air time ``A`` rises to ``g A² / 8`` (0.1 m for A = 0.29 s). Flights never overlap
    (the caller spaces them at least their air time apart).

    Args:
        times: (T,) s. landings: (E,) s. airtime: (E,) s.

    Returns:
        (T,) float64 m, >= 0.
    """
    out = np.zeros_like(times)
    if len(landings) == 0:
        return out
    order = np.argsort(landings)
    land = np.asarray(landings, dtype=np.float64)[order]
    air = np.asarray(airtime, dtype=np.float64)[order]
    k = np.clip(np.searchsorted(land, times, side="left"), 0, len(land) - 1)  # next landing
    u = times - (land[k] - air[k])  # time since take-off
    inside = (u >= 0) & (u <= air[k])
    out[inside] = 0.5 * GRAVITY * u[inside] * (air[k][inside] - u[inside])
    return out
