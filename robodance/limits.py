"""The sane range of every numeric option, and the memory budget, in one place.

The CLI's argparse types (:meth:`Range.arg`), the library's own checks (:meth:`Range.check`) and
any other front end (a studio) read the ranges from here, so they agree on what is accepted and
say it in the same words. A value outside its range is a :class:`~robodance.errors.UsageError`
naming the option and the range; work that would allocate more than :func:`memory_budget` is
refused up front by :func:`check_memory`, naming what asked for it and the size.

This module imports nothing else from robodance but :mod:`robodance.errors`.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final, TypeVar

from robodance.errors import UsageError

__all__ = [
    "BPM",
    "DANCE_SECONDS",
    "EVAL_SAMPLES",
    "FILTER_WINDOW",
    "FPS",
    "MEMORY_BUDGET_ENV",
    "SPEED",
    "XSERIES_BAUDS",
    "Range",
    "baud_arg",
    "check_baud",
    "check_memory",
    "count_arg",
    "finite_arg",
    "format_bytes",
    "fraction_arg",
    "memory_budget",
    "number_arg",
    "positive_arg",
]


@dataclass(frozen=True)
class Range:
    """A closed or half-open interval of accepted values, with its unit and meaning.

    Attributes:
        what: What the value is ("frame rate"), for messages.
        lo: Lowest accepted value (excluded when ``lo_open``).
        hi: Highest accepted value (included).
        unit: Unit shown after the numbers ("fps", "s", "BPM", "" for a factor).
        lo_open: ``lo`` itself is refused (a rate of 0 is no rate).
        why: One short reason for the bounds, shown in ``--help`` and messages.
    """

    what: str
    lo: float
    hi: float
    unit: str = ""
    lo_open: bool = False
    why: str = ""

    def describe(self) -> str:
        """``"> 0 and at most 1000 fps"``, ``"between 0.05 and 20"``."""
        unit = f" {self.unit}" if self.unit else ""
        if self.lo_open and self.lo == 0:
            return f"> 0 and at most {self.hi:g}{unit}"
        return f"between {self.lo:g} and {self.hi:g}{unit}"

    def contains(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        # A relative slack of 1e-9: a fitted 30 BPM may come out as 29.999999999999993.
        eps = 1e-9 * max(1.0, abs(self.lo), abs(self.hi))
        above = value > self.lo if self.lo_open else value >= self.lo - eps
        return above and value <= self.hi + eps

    def refusal(self, option: str, got: object) -> str:
        """The one-line message for a value out of range."""
        why = f" ({self.why})" if self.why else ""
        return f"{option} must be {self.describe()}, got {got}{why}"

    def check(self, value: float, option: str) -> float:
        """Return ``value`` as a float if it is in range, else raise :class:`UsageError` naming
        ``option`` (``"--fps"``, or a parameter name in library calls)."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise UsageError(f"{option} must be a number, got {value!r}") from None
        if not self.contains(v):
            raise UsageError(self.refusal(option, f"{v:g}"))
        return v

    def arg(self, option: str) -> Callable[[str], float]:
        """An argparse ``type=`` for ``option``: a value out of range raises :class:`UsageError`
        (which argparse lets through) with the same message as :meth:`check`."""

        def parse(text: str) -> float:
            try:
                v = float(text)
            except ValueError:
                raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
            if not self.contains(v):
                raise UsageError(self.refusal(option, text))
            return v

        parse.__name__ = self.what.replace(" ", "_")  # argparse shows it for unexpected errors
        return parse


_N = TypeVar("_N", int, float)


def number_arg(kind: Callable[[str], _N], rule: str, ok: Callable[[_N], bool]) -> Callable[[str], _N]:
    """An argparse ``type=`` that reads a number with ``kind`` (``int`` or ``float``) and refuses
    one that ``ok`` rejects, saying ``"{rule}, got '<text>'"``: the plain rules (> 0, finite, in
    [0, 1], >= 0) of options that have no :class:`Range` of their own."""

    def parse(text: str) -> _N:
        try:
            v = kind(text)
        except ValueError:
            what = "a whole number" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"{rule}, got {text!r}")
        return v

    return parse


#: argparse types for the plain rules: a positive number, any finite number, a share in [0, 1],
#: a count (a whole number >= 0).
positive_arg: Final = number_arg(float, "must be > 0", lambda v: math.isfinite(v) and v > 0)
finite_arg: Final = number_arg(float, "must be a finite number", math.isfinite)
fraction_arg: Final = number_arg(float, "must lie in [0, 1]", lambda v: 0.0 <= v <= 1.0)
count_arg: Final = number_arg(int, "must be >= 0", lambda v: v >= 0)


#: Frame rate of pose sequences and videos: high-speed mocap runs at 240-480 fps.
FPS: Final = Range("frame rate", 0.0, 1000.0, "fps", lo_open=True, why="high-speed mocap is 480 fps")
#: Length of a generated or evaluated dance.
DANCE_SECONDS: Final = Range("dance length", 0.0, 3600.0, "s", lo_open=True, why="an hour")
#: Tempo factor of a play or a feasibility check: 20x slower to 20x faster.
SPEED: Final = Range("tempo factor", 0.05, 20.0, why="1/20 to 20 times the dance's tempo")
#: Tempo: 30 BPM is a 2 s beat, slower than any vilamba kala; 300 BPM a 0.2 s beat, faster than
#: a druta kala akshara.
BPM: Final = Range("tempo", 30.0, 300.0, "BPM", why="a 2 s to a 0.2 s beat")

#: Window of a running filter over frames (outlier median, Savitzky-Golay).
FILTER_WINDOW: Final = Range("filter window", 3, 1001, "frames", why="over half a minute at 30 fps")
#: Generated dances per model in an evaluation.
EVAL_SAMPLES: Final = Range("number of generated dances", 1, 1000)

#: Every rate an X-series servo's Baud Rate (8) register can select, in register order (0..7).
XSERIES_BAUDS: Final[tuple[int, ...]] = (9600, 57600, 115200, 1_000_000, 2_000_000, 3_000_000, 4_000_000,
                                         4_500_000)  # fmt: skip


def check_baud(baud: int, option: str = "--baud", *, rates: tuple[int, ...] = XSERIES_BAUDS) -> int:
    """Return ``baud`` if a Dynamixel (X-series) can be set to it, else raise :class:`UsageError`."""
    if baud not in rates:
        raise UsageError(
            f"{option} {baud}: no Dynamixel runs at that rate; use one of {', '.join(map(str, rates))}"
        )
    return baud


def baud_arg(text: str) -> int:
    """argparse ``type=`` for ``--baud`` of a servo (one of :data:`XSERIES_BAUDS`)."""
    try:
        baud = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of bit/s, got {text!r}") from None
    return check_baud(baud)


# --- memory --------------------------------------------------------------------------------------

#: Environment variable that sets the memory budget in GiB (default 4).
MEMORY_BUDGET_ENV: Final = "ROBODANCE_MEMORY_GIB"
_DEFAULT_BUDGET_GIB: Final = 4.0


def memory_budget() -> int:
    """Bytes one array-building step may allocate: ``$ROBODANCE_MEMORY_GIB`` GiB (default 4)."""
    text = os.environ.get(MEMORY_BUDGET_ENV, "")
    try:
        gib = float(text) if text else _DEFAULT_BUDGET_GIB
    except ValueError:
        raise UsageError(f"{MEMORY_BUDGET_ENV}={text!r}: expected a number of GiB") from None
    if not (math.isfinite(gib) and gib > 0):
        raise UsageError(f"{MEMORY_BUDGET_ENV}={text!r}: expected a number of GiB > 0")
    return int(gib * 2**30)


def format_bytes(n: float) -> str:
    """``1536`` -> ``"1.5 KiB"``; up to PiB."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"  # pragma: no cover - the loop returns


def check_memory(nbytes: float, what: str) -> None:
    """Refuse, before allocating, work that needs more than :func:`memory_budget` bytes.

    ``what`` names the cause with the option and its value, e.g. ``"--speed 0.05 on a 600 s
    dance (1.2e+06 ticks to check)"``; the message adds the size and the budget.
    """
    budget = memory_budget()
    if not nbytes <= budget:  # also catches NaN
        raise UsageError(
            f"{what} needs about {format_bytes(nbytes)} of memory, more than the budget of "
            f"{format_bytes(budget)} (set {MEMORY_BUDGET_ENV} to change it)"
        )
