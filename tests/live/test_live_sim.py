"""``robodance live --sim``: a minute of improvised dance, checked ahead, recorded, replayed; Ctrl-C;
a window that fails its check."""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robodance.live.control import Controls
from robodance.live.session import LiveOptions, build_source
from robodance.live.source import LiveSource
from robodance.robot.choreo import load_choreography
from robodance.robot.config import RobotConfig
from robodance.robot.feasibility import check_feasibility
from robodance.session import SimOptions, simulate
from robodance.telemetry import PHASES

Cli = Callable[..., tuple[int, str, str]]


def _npz(path: Path) -> dict[str, Any]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _dance(tel: dict[str, Any]) -> np.ndarray:
    return np.asarray(tel["commanded"][tel["phase"] == PHASES.index("dance")])


def test_a_minute_live_is_checked_ahead_recorded_and_replays_identically(
    cli: Cli, robot: RobotConfig
) -> None:
    code, out, err = cli(
        "live", "--sim", "--seconds", "60", "--record", "x.chor.json", "--telemetry", "live.npz"
    )
    assert code == 0, err
    assert "danced" in out and "(completed)" in out and "0 unchecked" in out
    tel = _npz(Path("live.npz"))
    # every tick sampled checked dance, at least 0.5 s ahead until the end was planned
    dance_t, checked = tel["series_dance_t"], tel["series_checked_until"]
    assert np.all(dance_t <= checked + 1e-9)
    margin = tel["series_margin"]
    ahead = dance_t < 59.0
    assert margin[ahead].min() >= 0.5 and np.all(tel["series_rate"] == 1.0)
    # one series entry per sample: the first pose, then every dance tick
    assert len(dance_t) == 1 + int(np.sum(tel["phase"] == PHASES.index("dance")))
    chor = load_choreography("x.chor.json")
    assert chor.duration >= 60.0 and chor.times is None and chor.fps == 30.0
    assert check_feasibility(chor, robot).ok
    assert Path("x.poses.npz").exists()
    code, out, err = cli("check", "x.chor.json")
    assert code == 0, err
    # the recording moves: it is a dance, not a robot standing at home
    assert np.ptp(chor.positions, axis=0).max() > 0.3
    # `play` replays it as it was danced (the same play loop, without a video)
    res = simulate(chor, robot, SimOptions(telemetry_path=Path("replay.npz")))
    assert res.report.completed
    live, replay = _dance(tel), _dance(_npz(Path("replay.npz")))
    n = min(len(live), len(replay))
    assert abs(len(live) - len(replay)) <= 2 and n > 5900
    np.testing.assert_allclose(replay[:n], live[:n], atol=2e-5)


def test_ctrl_c_stops_by_the_stop_policy_and_keeps_the_recording(
    cli: Cli, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A dance without --seconds runs until Ctrl-C: deliver it from another thread once 3 s have
    # been danced (the play loop's own handler is in place then), waiting at most 300 s of wall time.
    fired, dancing = threading.Event(), threading.Event()
    real = LiveSource.sample

    def sample(self: LiveSource, t: float) -> np.ndarray:
        if t > 3.0:
            dancing.set()
        return real(self, t)

    monkeypatch.setattr(LiveSource, "sample", sample)

    def interrupt() -> None:
        if dancing.wait(timeout=300.0):
            fired.set()
            os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=interrupt, daemon=True)
    thread.start()
    code, out, err = cli("live", "--sim", "--record", "c.chor.json", "--telemetry", "c.npz")
    thread.join(timeout=5.0)
    assert fired.is_set()
    assert code == 130, err
    assert "(interrupted)" in out
    tel = _npz(Path("c.npz"))
    assert "interrupted" in [str(e) for e in tel["event_text"]]
    chor = load_choreography("c.chor.json")
    assert chor.num_frames > 10
    # what was recorded is what was danced: the recording's frames up to the stop
    dance_t = tel["series_dance_t"]
    assert chor.duration <= dance_t.max() + 1.0 / chor.fps + 1e-9


def _source(robot: RobotConfig, **kw: Any) -> tuple[LiveSource, Controls]:
    controls = Controls()
    src, _ = build_source(robot, LiveOptions(**kw), controls=controls)
    return src, controls


def _play(src: LiveSource, t0: float, seconds: float, rate: float = 100.0) -> np.ndarray:
    ts = t0 + np.arange(round(seconds * rate)) / rate
    return np.array([src.sample(float(t)) for t in ts])


def test_a_window_that_fails_its_check_is_replaced_by_a_checked_recovery(
    robot: RobotConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    from robodance.live import source as source_mod
    from robodance.robot.feasibility import Violation

    src, _ = _source(robot, seconds=8.0)
    real, real_recover = source_mod.WindowChecker.check, source_mod.LiveSource._recover
    recovering = [False]

    def failing(
        self: Any, t: np.ndarray, q: np.ndarray, before: Any = None, *, open_end: bool = False
    ) -> list[Any]:
        found = real(self, t, q, before, open_end=open_end)
        # every dancing window that ends between 2 and 3 s is refused; the recovery motion is not
        if 2.0 <= t[-1] <= 3.0 and not recovering[0]:
            found.append(Violation("collision", "a / b", float(t[-1]), len(t) - 1, 9.0, 0.0, "mm", float(t[-1]),
                                   float(t[-1])))  # fmt: skip
        return found

    def recover(self: Any, snap: Any) -> None:
        recovering[0] = True
        try:
            real_recover(self, snap)
        finally:
            recovering[0] = False

    monkeypatch.setattr(source_mod.LiveSource, "_recover", recover)
    monkeypatch.setattr(source_mod.WindowChecker, "check", failing)
    q = _play(src, 0.06, 6.0)
    st = src.stats
    assert st.rejected >= 3 and st.recoveries >= 1 and st.unchecked_samples == 0
    # the recovery moved the robot toward home: it ends closer to home than where it was at 2 s
    home = np.clip(robot.home, robot.lower, robot.upper)
    at2, at3 = q[int(1.94 * 100)], q[int(3.0 * 100)]
    assert np.linalg.norm(at3 - home) < np.linalg.norm(at2 - home)
