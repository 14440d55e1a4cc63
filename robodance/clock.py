"""Waiting for a deadline on a clock: sleep until close to it, then spin.

One implementation for every clock that paces real time (the play loop's wall clock, the audio
clock that follows a song, the virtual bus's own loop). ``time.sleep`` overshoots by up to a few
hundred microseconds (more on a loaded machine), so the wait sleeps until ``spin`` s before the
deadline and spins the rest: jitter well under 1 ms. ``longest`` caps one sleep, for clocks whose
``now`` can jump (a sound card's time starts when its first buffer is out).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

__all__ = ["wait_until"]


def wait_until(
    now: Callable[[], float], t: float, spin: float, *, wake: float | None = None, longest: float = math.inf
) -> None:
    """Return once ``now() >= t``.

    Args:
        now: The clock, s.
        t: The deadline on that clock, s.
        spin: Closer than this to the deadline, spin instead of sleeping, s.
        wake: A sleep ends this long before the deadline, s (default ``spin``).
        longest: Longest single sleep, s (``now`` is read again after each).
    """
    early = spin if wake is None else wake
    while True:
        remaining = t - now()
        if remaining <= 0:
            return
        if remaining > spin:
            time.sleep(min(remaining - early, longest))
