"""Thala (the rhythmic cycle) and laya (the speed): the beat grid every corpus take is set to.

A *thala* is a cycle of beats (aksharas) grouped into sections (angas); the first beat of the
cycle is the *sam*. An adavu is danced to a *sollu* (spoken syllables, one per stroke); in the
first speed each stroke takes one beat, and each further speed doubles the strokes per beat, so
that one pass of the same sollu fills half, then a quarter of the cycle. Standard Carnatic
practice (e.g. P. Sambamoorthy, *South Indian Music*, book I, ch. on tala):

========================  =====  ===========================================
thala                     beats  angas (laghu / drutam / chapu groupings)
========================  =====  ===========================================
adi (chatusra triputa)    8      4 + 2 + 2 (a four-beat laghu and two drutams)
rupaka (chatusra)         6      2 + 4 (a drutam then a four-beat laghu)
misra chapu               7      3 + 2 + 2
khanda chapu              5      2 + 3
========================  =====  ===========================================

Laya here is the *speed* (kaalam) the adavu is danced in, as strokes per beat:
``vilambita`` (first speed) 1, ``madhya`` (second) 2, ``drut`` (third) 4.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
from scipy.ndimage import gaussian_filter1d

from robodance._types import F64
from robodance.errors import UsageError

__all__ = ["LAYAS", "THALAS", "BeatClock", "Thala", "parse_choice"]


@dataclass(frozen=True)
class Thala:
    """One thala.

    Attributes:
        name: Key in :data:`THALAS`.
        angas: Beats per section, in order; their sum is the cycle length.
    """

    name: str
    angas: tuple[int, ...]

    @property
    def beats(self) -> int:
        """Beats per cycle."""
        return sum(self.angas)


THALAS: Final[dict[str, Thala]] = {
    t.name: t
    for t in (
        Thala("adi", (4, 2, 2)),
        Thala("rupaka", (2, 4)),
        Thala("misra_chapu", (3, 2, 2)),
        Thala("khanda_chapu", (2, 3)),
    )
}

#: Laya name -> strokes (sollu syllables) per beat.
LAYAS: Final[dict[str, int]] = {"vilambita": 1, "madhya": 2, "drut": 4}


def parse_choice(values: str | Sequence[str] | None, valid: Sequence[str], what: str) -> tuple[str, ...]:
    """Normalise a comma-separated string or a list of names to a tuple of valid names.

    ``None`` or ``"all"`` means every valid name. Raises :class:`UsageError` naming the valid
    choices for an unknown or empty selection.
    """
    if values is None:
        return tuple(valid)
    items = values.split(",") if isinstance(values, str) else list(values)
    names = [str(v).strip().lower().replace("-", "_") for v in items if str(v).strip()]
    if names == ["all"]:
        return tuple(valid)
    if not names:
        raise UsageError(f"no {what} given; choose from {', '.join(valid)}")
    for n in names:
        if n not in valid:
            raise UsageError(f"unknown {what} {n!r}; choose from {', '.join(valid)}")
    return tuple(dict.fromkeys(names))


@dataclass(frozen=True)
class BeatClock:
    """When the beats fall: nominal time (beats × 60 / bpm) -> performed time, with tempo drift.

    Dancers and their accompanists keep the tempo only so well: the clock's tempo wanders slowly
    (a few per cent over some seconds) around ``bpm`` and comes back to it on average over the
    take, so the take's mean tempo is ``bpm`` exactly.

    Attributes:
        bpm: Mean tempo, beats per minute.
        nominal: (N,) s, a grid of nominal times; performed: (N,) s, rising, their performed times.
    """

    bpm: float
    nominal: F64
    performed: F64

    @classmethod
    def sample(cls, rng: np.random.Generator, bpm: float, duration: float, drift: float = 0.02) -> BeatClock:
        """A clock for a take of ``duration`` s whose tempo wanders with SD ``drift`` (relative)."""
        step = 0.25
        grid = np.arange(-10.0, duration + 30.0, step)
        sigma = 3.0 / step  # the tempo changes over ~3 s
        wobble = gaussian_filter1d(rng.normal(0.0, 1.0, len(grid)), sigma, mode="nearest")
        wobble *= drift / max(float(np.std(wobble)), 1e-12)
        inside = (grid >= 0) & (grid <= duration)
        wobble -= wobble[inside].mean() if inside.any() else 0.0
        # d(performed)/d(nominal) = 1 / (1 + tempo deviation); pin 0 -> 0.
        rate = 1.0 / (1.0 + np.clip(wobble, -0.2, 0.2))
        performed = np.concatenate([[0.0], np.cumsum(rate[:-1] * step)])
        performed -= np.interp(0.0, grid, performed)
        return cls(bpm, grid, performed)

    def time(self, nominal: float) -> float:
        """Performed time (s) of a nominal time (s)."""
        return float(np.interp(nominal, self.nominal, self.performed))

    def beats(self, t: F64) -> F64:
        """Beat position (beats since the take start) at performed times ``t`` (s)."""
        out: F64 = np.interp(t, self.performed, self.nominal) * (self.bpm / 60.0)
        return out
