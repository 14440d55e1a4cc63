"""Tap tempo: the BPM of a sequence of taps (Enter presses), robust to a missed or doubled tap.

Beat trackers are often fooled by half or double tempo on Carnatic music; a person tapping
along to the thala knows better. :func:`tempo_from_taps` is the maths; ``robodance music tap``
(``robodance/cli/music.py``) feeds it the times of Enter presses.

The estimate is the least-squares slope of tap time against beat number, which uses every tap
(the mean interval would use only the first and the last). Beat numbers come from the median
interval, so a missed tap (an interval of about two beats) counts as two beats and a bounce (a
second tap within 40 % of a beat) is dropped. A pause longer than ``reset_after`` starts over.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from robodance.errors import UsageError
from robodance.limits import BPM

__all__ = ["BPM_MAX", "BPM_MIN", "TapTempo", "check_bpm", "tempo_from_taps"]

#: Tempo range robodance accepts anywhere (``--bpm``, taps, detection): :data:`robodance.limits.BPM`.
BPM_MIN, BPM_MAX = BPM.lo, BPM.hi


def check_bpm(bpm: float, *, what: str = "--bpm") -> float:
    """Return ``bpm`` as a float if it lies in [30, 300], else raise :class:`UsageError`."""
    if not (isinstance(bpm, int | float) and BPM.contains(float(bpm))):
        raise UsageError(f"{what} must be between {BPM_MIN:g} and {BPM_MAX:g} BPM, got {bpm}")
    return float(bpm)


@dataclass(frozen=True)
class TapTempo:
    """Result of :func:`tempo_from_taps`.

    Attributes:
        bpm: Tempo in beats per minute.
        taps: Taps used (after a reset and dropping bounces).
        beats: Beats spanned by those taps (more than ``taps - 1`` when a tap was missed).
        jitter: RMS deviation of the taps from the fitted grid, s.
    """

    bpm: float
    taps: int
    beats: int
    jitter: float


def tempo_from_taps(times: Sequence[float], *, reset_after: float = 3.0) -> TapTempo:
    """The tempo of taps at ``times`` (s, increasing; any origin).

    Args:
        times: Tap times in seconds.
        reset_after: A gap longer than this (s) discards the taps before it.

    Raises:
        UsageError: fewer than 3 usable taps, times that go backwards, or a tempo outside
            30-300 BPM.
    """
    t = np.asarray(list(times), dtype=np.float64)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise UsageError("tap times must be finite numbers")
    if t.size >= 2 and np.any(np.diff(t) < 0):
        raise UsageError("tap times must not go backwards")
    if t.size >= 2:
        gaps = np.flatnonzero(np.diff(t) > reset_after)
        if gaps.size:
            t = t[gaps[-1] + 1 :]
    if t.size < 3:
        raise UsageError(f"need at least 3 taps to find a tempo, got {t.size}")
    # Drop bounces: a tap closer than 40 % of the median interval to the previous kept one.
    median = float(np.median(np.diff(t)))
    if median <= 0:
        raise UsageError("taps are all at the same time; tap once per beat")
    kept = [t[0]]
    for x in t[1:]:
        if x - kept[-1] >= 0.4 * median:
            kept.append(x)
    k = np.asarray(kept)
    if k.size < 3:
        raise UsageError(f"need at least 3 taps to find a tempo, got {k.size} after dropping double taps")
    median = float(np.median(np.diff(k)))
    steps = np.maximum(1, np.rint(np.diff(k) / median)).astype(np.int64)
    index = np.concatenate([[0], np.cumsum(steps)]).astype(np.float64)
    slope, intercept = np.polyfit(index, k, 1)
    bpm = 60.0 / float(slope)
    residual = k - (slope * index + intercept)
    check_bpm(bpm, what="the tapped tempo")
    return TapTempo(
        bpm=bpm, taps=int(k.size), beats=int(index[-1]), jitter=float(np.sqrt(np.mean(residual**2)))
    )
