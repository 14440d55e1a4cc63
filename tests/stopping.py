"""Fixture bodies that start things (virtual buses, simulated boards) and stop every one of them
at the end of the test, whatever the test did."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, Protocol, TypeVar


class Stops(Protocol):
    def stop(self) -> None: ...


_T = TypeVar("_T", bound=Stops)


def stopping(start: Callable[..., _T]) -> Iterator[Callable[..., _T]]:
    """``yield from stopping(start)`` in a fixture: the test gets ``make(...)`` = ``start(...)``,
    and everything made is stopped when the test ends, in the order it was made."""
    made: list[_T] = []

    def make(*args: Any, **kw: Any) -> _T:
        thing = start(*args, **kw)
        made.append(thing)
        return thing

    yield make
    for thing in made:
        thing.stop()
