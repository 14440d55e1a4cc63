"""Tap tempo: the BPM of a sequence of taps (Space or Enter presses), robust to a missed or doubled tap.

Beat trackers are often fooled by half or double tempo on Carnatic music; a person tapping
along to the thala knows better. :func:`tempo_from_taps` is the maths; :func:`read_key_taps`
reads a terminal key by key (Space or Enter is a tap, ``q`` or Ctrl-D ends), which
``robodance music tap`` (``robodance/cli/music.py``) uses.

Keys pressed before the prompt (while Python starts, say) sit in the terminal's input queue and
would all be read at once, a bunch of taps a few µs apart: :func:`read_key_taps` discards that
queue when it starts, and a read that returns several tap keys at once (type-ahead, or the reader
fell behind) counts as one tap, since their real times are lost.

The estimate is the least-squares slope of tap time against beat number, which uses every tap
(the mean interval would use only the first and the last). Beat numbers come from the median
interval, so a missed tap (an interval of about two beats) counts as two beats and a bounce (a
second tap within 40 % of a beat) is dropped. A pause longer than ``reset_after`` starts over.
"""

from __future__ import annotations

import logging
import os
import select
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from robodance.errors import UsageError
from robodance.limits import BPM

log = logging.getLogger(__name__)

__all__ = ["BPM_MAX", "BPM_MIN", "TAP_KEYS", "TapTempo", "check_bpm", "read_key_taps", "tempo_from_taps"]

#: Keys that tap: Space and Enter (a terminal in cbreak mode sends Enter as ``\n`` or ``\r``).
TAP_KEYS: Final[frozenset[str]] = frozenset(" \n\r")
#: Keys that end the tapping: ``q`` and Ctrl-D (EOT).
_END_KEYS: Final[frozenset[str]] = frozenset("qQ\x04")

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


def read_key_taps(
    fd: int,
    *,
    clock: Callable[[], float] = time.monotonic,
    on_tap: Callable[[list[float]], None] | None = None,
    timeout: float | None = None,
    on_ready: Callable[[], None] | None = None,
) -> list[float]:
    """Tap times (``clock()`` s) of Space/Enter presses on the terminal ``fd``, until ``q``,
    Ctrl-D, end of input or ``timeout`` s without a key.

    The terminal is put in cbreak mode (keys arrive one by one, unechoed, without Enter) and
    restored on the way out. Input queued before the call is discarded; a read holding several
    tap keys is one tap (module doc). ``on_tap(times)`` is called after each tap (to print the
    running tempo), ``on_ready()`` once the queue is discarded and keys count. Other keys are
    ignored.
    """
    import termios
    import tty

    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd, termios.TCSANOW)
        termios.tcflush(fd, termios.TCIFLUSH)  # taps sent before the prompt would come as a bunch
        if on_ready is not None:
            on_ready()
        times: list[float] = []
        while True:
            ready, _, _ = select.select([fd], [], [], timeout)
            if not ready:
                break
            chunk = os.read(fd, 1024).decode("utf-8", errors="replace")
            now = clock()
            if not chunk:
                break
            taps = sum(ch in TAP_KEYS for ch in chunk.split("q")[0].split("\x04")[0])
            if taps:
                if taps > 1:
                    log.debug("%d tap keys in one read: counted once", taps)
                times.append(now)
                if on_tap is not None:
                    on_tap(times)
            if any(ch in _END_KEYS for ch in chunk):
                break
        return times
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
