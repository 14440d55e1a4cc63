"""robodance.clock.wait_until on a fake clock: it returns only at or after the deadline, no sleep
ends later than ``wake`` before it, no single sleep is longer than ``longest``, and it spins (no
sleep) within ``spin`` of the deadline."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robodance import clock


class FakeTime:
    """A clock that moves only when slept on (plus ``tick`` per reading: a spin costs time)."""

    def __init__(self, tick: float, overshoot: float) -> None:
        self.t, self.tick, self.overshoot = 0.0, tick, overshoot
        self.sleeps: list[tuple[float, float]] = []  # (at, for how long)

    def now(self) -> float:
        self.t += self.tick
        return self.t

    def sleep(self, s: float) -> None:
        assert s >= 0
        self.sleeps.append((self.t, s))
        self.t += s + self.overshoot


@given(
    deadline=st.floats(0.0, 2.0),
    spin=st.floats(1e-4, 5e-3),
    wake_share=st.floats(0.0, 1.0),
    longest=st.one_of(st.just(math.inf), st.floats(0.01, 0.5)),
    tick=st.floats(1e-6, 1e-4),
)
def test_waits_until_the_deadline_and_sleeps_no_later_than_asked(
    deadline: float, spin: float, wake_share: float, longest: float, tick: float
) -> None:
    fake = FakeTime(tick, overshoot=0.0)
    wake = spin * wake_share
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(clock.time, "sleep", fake.sleep)
        clock.wait_until(fake.now, deadline, spin, wake=wake, longest=longest)
    assert fake.t >= deadline
    for at, s in fake.sleeps:
        assert s <= longest
        assert at + s <= deadline - wake + 1e-12  # a sleep ends at least `wake` before the deadline
        assert deadline - at > spin  # never sleeps within `spin` of it: spins there


def test_an_overshooting_sleep_still_returns_after_the_deadline() -> None:
    fake = FakeTime(1e-6, overshoot=0.003)  # a loaded machine: every sleep 3 ms late
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(clock.time, "sleep", fake.sleep)
        clock.wait_until(fake.now, 0.1, 0.001, longest=0.05)
    assert fake.t >= 0.1 and len(fake.sleeps) == 2  # 0.05 (the cap), then the rest
