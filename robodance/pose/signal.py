"""Signal conditioning shared by pose cleaning and retargeting: gap interpolation, the One-Euro filter.

The one home of these formulas: :mod:`robodance.pose.clean` runs them on keypoints (with a
presence mask, speed as the norm of a point's velocity in torso lengths), and
:mod:`robodance.retarget.filters` on landmark and joint channels (every sample present, speed
per channel). Pure numpy, along axis 0 (time).

One-Euro: Casiez, Roussel & Vogel, "1€ Filter: A Simple Speed-based Low-pass Filter for Noisy
Input in Interactive Systems", CHI 2012. A first-order low-pass whose cutoff rises with the
signal's speed: little jitter at rest, little lag in fast moves.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from robodance._types import F64, Bool

__all__ = ["OneEuroStream", "interpolate_short_gaps", "last_good", "one_euro", "short_gaps"]


def last_good(ok: Bool) -> npt.NDArray[np.intp]:
    """(T,) index of the last good frame at or before each frame of the (T,) mask ``ok`` (-1 before the first)."""
    frames = np.arange(ok.shape[0])
    out: npt.NDArray[np.intp] = np.maximum.accumulate(np.where(ok, frames, -1))
    return out


def short_gaps(ok: Bool, max_gap: int) -> Bool:
    """(T,) True at the missing frames of an interior gap of at most ``max_gap`` frames.

    Args:
        ok: (T,) bool, which frames are good.
        max_gap: Longest gap (in frames) that counts as short.

    Gaps before the first or after the last good frame are never short.
    """
    ok = np.asarray(ok, dtype=bool)
    t_count = ok.shape[0]
    frames = np.arange(t_count)
    last = last_good(ok)
    # Index of the next good frame at or after each frame (T after the last).
    nxt = np.minimum.accumulate(np.where(ok, frames, t_count)[::-1])[::-1]
    gap = nxt - last - 1  # length of the gap a frame lies in (0 for good frames)
    out: Bool = ~ok & (last >= 0) & (nxt < t_count) & (gap <= max_gap)
    return out


def interpolate_short_gaps(values: F64, ok: Bool, max_gap: int) -> tuple[F64, Bool]:
    """Linearly interpolate the short gaps (:func:`short_gaps`) of one channel group.

    Args:
        values: (T, D) samples; only rows where ``ok`` is True are read.
        ok: (T,) bool, which rows are good (the same for every column).
        max_gap: Gaps of at most this many frames are interpolated.

    Returns:
        ``(filled, short)``: a (T, D) float64 copy with the short gaps filled between their two
        good neighbours (other rows as given), and the (T,) mask of the rows filled.
    """
    x = np.array(values, dtype=np.float64, copy=True)
    short = short_gaps(ok, max_gap)
    if short.any():
        good = np.flatnonzero(ok)
        frames = np.flatnonzero(short)
        for d in range(x.shape[1]):
            x[frames, d] = np.interp(frames, good, x[good, d])
    return x, short


def _alpha(cutoff: F64 | float, dt: float) -> F64:
    """Smoothing factor of a first-order low-pass with ``cutoff`` Hz at period ``dt`` s."""
    tau = 1.0 / (2.0 * math.pi * np.asarray(cutoff, dtype=np.float64))
    return np.asarray(1.0 / (1.0 + tau / dt), dtype=np.float64)


def one_euro(
    x: F64,
    fps: float,
    *,
    min_cutoff: float,
    beta: float,
    d_cutoff: float = 1.0,
    points: bool = False,
    speed_unit: float = 1.0,
    present: Bool | None = None,
) -> F64:
    """The One-Euro filter along axis 0, causal.

    Args:
        x: (T, ...) samples at ``fps`` Hz.
        fps: Sample rate in Hz.
        min_cutoff: Cutoff at rest in Hz (lower: less jitter, more lag when slow).
        beta: Cutoff increase per unit of speed (Hz per ``speed_unit``/s; higher: less lag when fast).
        d_cutoff: Cutoff of the speed estimate in Hz.
        points: When True the last axis of ``x`` holds one point's coordinates and all of
            them share one cutoff, from the norm of the point's velocity; else every element
            is its own channel with the speed ``|dx/dt|``.
        speed_unit: Speed is measured in this unit (per second) before ``beta`` applies.
        present: Optional bool mask, the shape of ``x`` without the coordinate axis when
            ``points`` (else of ``x``). A missing sample passes through unchanged and the
            filter restarts at the first present sample after it, so that a point that
            reappears elsewhere is not dragged from where it vanished.

    Returns:
        Filtered samples, the shape of ``x``, float64.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.shape[0] == 0:
        return x.copy()
    dt = 1.0 / fps
    a_d = _alpha(d_cutoff, dt)
    out = x.copy()
    x_hat = x[0].copy()
    dx_hat = np.zeros(x.shape[1:])

    def cut(per_point: npt.NDArray[Any]) -> npt.NDArray[Any]:  # broadcast over the coordinate axis
        return per_point[..., None] if points else per_point

    alive = None if present is None else np.asarray(present[0], dtype=bool)
    for t in range(1, x.shape[0]):
        dx = (x[t] - x_hat) / dt
        dx_new = dx_hat + a_d * (dx - dx_hat)
        speed = (np.linalg.norm(dx_new, axis=-1) if points else np.abs(dx_new)) / speed_unit
        a = _alpha(min_cutoff + beta * speed, dt)
        x_new = x_hat + cut(a) * (x[t] - x_hat)
        if present is None or alive is None:
            x_hat, dx_hat = x_new, dx_new
            out[t] = x_hat
            continue
        here = np.asarray(present[t], dtype=bool)
        cont = cut(here & alive)
        x_hat = np.where(cont, x_new, np.where(cut(here), x[t], x_hat))
        dx_hat = np.where(cont, dx_new, np.where(cut(here), 0.0, dx_hat))
        out[t] = np.where(cut(here), x_hat, x[t])
        alive = here
    return out


class OneEuroStream:
    """:func:`one_euro` one sample at a time (every element its own channel, all present): the
    filter state carried from call to call, so a stream gives exactly what the batch filter gives
    on the whole signal (``robodance live`` filters as frames arrive)."""

    def __init__(self, fps: float, *, min_cutoff: float, beta: float, d_cutoff: float = 1.0) -> None:
        self.dt = 1.0 / fps
        self.min_cutoff, self.beta = min_cutoff, beta
        self._a_d = _alpha(d_cutoff, self.dt)
        self.x_hat: F64 | None = None
        self.dx_hat: F64 | None = None

    def __call__(self, x: F64) -> F64:
        """The filtered value of the next sample ``x`` (any shape, fixed over the stream)."""
        x = np.asarray(x, dtype=np.float64)
        if self.x_hat is None or self.dx_hat is None:
            self.x_hat, self.dx_hat = x.copy(), np.zeros_like(x)
            return x.copy()
        dx_new = self.dx_hat + self._a_d * ((x - self.x_hat) / self.dt - self.dx_hat)
        a = _alpha(self.min_cutoff + self.beta * np.abs(dx_new), self.dt)
        self.x_hat = self.x_hat + a * (x - self.x_hat)
        self.dx_hat = dx_new
        return self.x_hat.copy()

    def state(self) -> tuple[F64 | None, F64 | None]:
        """The filter state (for :meth:`set_state`)."""
        return (None if self.x_hat is None else self.x_hat.copy(),
                None if self.dx_hat is None else self.dx_hat.copy())  # fmt: skip

    def set_state(self, state: tuple[F64 | None, F64 | None]) -> None:
        x, dx = state
        self.x_hat = None if x is None else x.copy()
        self.dx_hat = None if dx is None else dx.copy()
