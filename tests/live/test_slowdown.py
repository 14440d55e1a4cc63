"""A live dance whose frames come too slowly (fault injection: a slow generator on a fake clock):
the playhead slows down only on timelines that pass the checks, what is played is what is
recorded, and the recording passes ``robodance check``."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from robodance.live.control import Controls
from robodance.live.session import LiveOptions, build_source
from robodance.live.source import LiveSource
from robodance.robot.choreo import Choreography
from robodance.robot.config import RobotConfig
from robodance.robot.feasibility import Violation, check_feasibility

RATE = 100.0  # control ticks per second of the fake clock


def _source(robot: RobotConfig, tmp_path: Any, seed: int) -> LiveSource:
    src, _ = build_source(
        robot, LiveOptions(seed=seed, record=tmp_path / "slow.chor.json"), controls=Controls()
    )
    return src


def _play(
    src: LiveSource, seconds: float, chunks_per_tick: Callable[[float], float]
) -> tuple[np.ndarray, np.ndarray]:
    """Drive ``src`` as the play loop does, one sample per tick of a fake clock, while a slow
    generator stands in for the worker thread: ``chunks_per_tick(t)`` chunks (0.1 s of dance each)
    are made per tick of play time t (a fraction accumulates). Then finish and play to the end."""
    lag = src.robot_config.servo_lag
    ts: list[float] = []
    out: list[np.ndarray] = []
    credit = 0.0
    with src.detached():
        k = 0
        while True:
            t = k / RATE
            if t >= seconds and not src._ending:
                src.finish()
            credit += chunks_per_tick(t) if t < seconds else 1.0
            while credit >= 1.0:
                credit -= 1.0
                src.work()
            if t > src.duration + 1e-9:
                break
            ts.append(min(t + lag, src.duration))
            out.append(src.sample(ts[-1]))
            k += 1
            assert k < 200 * RATE * seconds  # bounded by the fake clock: the end is planned long before
    return np.array(ts), np.array(out)


def _played_on(chor: Choreography, ts: np.ndarray) -> np.ndarray:
    t = chor.frame_times
    return np.stack([np.interp(ts, t, chor.positions[:, j]) for j in range(chor.positions.shape[1])], axis=1)


@pytest.mark.parametrize(
    ("seed", "schedule"),
    [
        # 0.1 s of dance per 0.2 s of play from 2 s on: half speed, for 6 s
        (3, lambda t: 1.0 if t < 2.0 else 0.05),
        # a stall: no frames at all for 2.5 s (the margin runs down to its floor), then fast again
        (4, lambda t: 1.0 if t < 2.0 or t > 4.5 else 0.0),
    ],
    ids=["half-speed", "stall"],
)
def test_a_slow_generator_slows_the_playhead_on_checked_timelines_only(
    robot: RobotConfig, tmp_path: Any, seed: int, schedule: Callable[[float], float]
) -> None:
    src = _source(robot, tmp_path, seed)
    ts, played = _play(src, 8.0, schedule)
    st = src.stats
    rate = np.array(src.dt / np.array(src._durs))
    # the generator fell behind: the playhead slowed down, on timelines the checker saw
    assert st.slowed_ticks > 50 and rate.min() < 0.6 and st.timing_checks > 10
    # and never played a frame, or a timing, that was not checked
    assert st.unchecked_samples == 0 and st.unchecked_timing == 0
    chor = src.recording()
    assert chor.times is not None
    # what was played is the recording: the frames at their play times, linear between them
    np.testing.assert_allclose(played, _played_on(chor, ts), atol=1e-9)
    # and the recording, as written to the file, passes every check
    report = check_feasibility(Choreography.from_json(chor.to_json()), robot)
    assert report.ok, report.table()
    assert chor.duration > 9.0  # it slowed down: 8 s of play covered less than 8 s of dance, then home


def test_the_check_decides_each_rate_change(
    robot: RobotConfig, tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A timing checker that refuses any rate step over 0.05 per segment: the playhead slows down
    in those steps only (the slowdown is the checker's decision, not a formula beside it)."""
    src = _source(robot, tmp_path, 5)
    real = src.timing.check
    refused = [0]

    def strict(t: np.ndarray, q: np.ndarray, before: Any = None, *, open_end: bool = False) -> list[Any]:
        bt = before[0]
        d_prev, d_new = t[0] - bt[-1], t[1] - t[0]
        if abs(src.dt / d_new - src.dt / d_prev) > 0.05 + 1e-9:
            refused[0] += 1
            return [Violation("accel", "test", float(t[0]), 0, 1.0, 0.0, "rad/s²", float(t[0]), float(t[0]))]
        return real(t, q, before, open_end=open_end)

    monkeypatch.setattr(src.timing, "check", strict)
    _play(src, 6.0, lambda t: 1.0 if t < 2.0 else 0.06)
    rate = src.dt / np.array(src._durs)
    assert refused[0] > 0 and rate.min() < 0.8 and src.stats.unchecked_samples == 0
    assert np.max(np.abs(np.diff(rate))) <= 0.05 + 1e-6
    assert src.stats.unchecked_timing == 0
