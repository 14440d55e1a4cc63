"""Steering a live dance through its control socket: every command changes what the robot does
within the re-planning horizon, nothing unchecked plays, bad commands get a clear answer."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from robodance.errors import UsageError
from robodance.live.control import Controls, ControlServer, parse_command, send
from robodance.live.session import LiveOptions, build_source
from robodance.live.source import LiveSource
from robodance.robot.config import RobotConfig

RATE = 100.0


class Driver:
    """Samples a source as the play loop does, one control tick at a time."""

    def __init__(self, src: LiveSource) -> None:
        self.src, self.k = src, 0

    def run(self, seconds: float) -> np.ndarray:
        out = []
        for _ in range(round(seconds * RATE)):
            out.append(self.src.sample(self.k / RATE + self.src.robot_config.servo_lag))
            self.k += 1
        return np.array(out)


@pytest.fixture
def steered(robot: RobotConfig, tmp_path: Path) -> Iterator[tuple[Driver, Path, Controls]]:
    controls = Controls()
    src, _ = build_source(robot, LiveOptions(seed=4, bpm=90.0), controls=controls)
    path = tmp_path / "ctl.sock"
    server = ControlServer(controls, path)
    try:
        yield Driver(src), path, controls
    finally:
        server.close()
    assert not path.exists()


def test_hold_home_and_dance_through_the_socket(
    steered: tuple[Driver, Path, Controls], robot: RobotConfig
) -> None:
    drive, path, _ = steered
    moving = drive.run(3.0)
    assert np.ptp(moving[-100:], axis=0).max() > 0.02  # it dances
    (ans,) = send(path, "hold")
    assert ans["ok"] and ans["settings"]["mode"] == "hold"
    held = drive.run(2.0)
    assert np.ptp(held[-100:], axis=0).max() < 1e-6  # braked to a stop and still
    (ans,) = send(path, "dance")
    assert ans["settings"]["mode"] == "dance"
    again = drive.run(2.0)
    assert np.ptp(again[-100:], axis=0).max() > 0.02
    send(path, "home")
    homed = drive.run(4.0)
    home = np.clip(robot.home, robot.lower, robot.upper)
    assert np.abs(homed[-1] - home).max() < 1e-3 and np.ptp(homed[-50:], axis=0).max() < 1e-6
    st = drive.src.stats
    assert st.replans >= 3 and st.unchecked_samples == 0


def test_energy_mirror_status_and_bad_commands(
    steered: tuple[Driver, Path, Controls], robot: RobotConfig
) -> None:
    drive, path, controls = steered
    drive.run(1.0)
    answers = send(path, "energy down", "energy 1", "mirror", "bpm 120", "status", "jump", "energy 9")
    assert [a["ok"] for a in answers] == [True, True, True, True, True, False, False]
    assert answers[0]["settings"]["energy"] == 2 and answers[1]["settings"]["energy"] == 1
    assert answers[2]["settings"]["mirror"] is True
    figures = answers[4]["figures"]
    assert {"tempo", "beat_phase", "margin", "worst_load", "rate"} <= set(figures)
    assert figures["tempo"] == 120.0 and figures["margin"] >= 0.1
    assert "unknown command 'jump'" in answers[5]["error"] and "energy takes" in answers[6]["error"]
    # energy 1: the moves shrink toward home (amplitude 0.45)
    calm = drive.run(4.0)[-200:]
    home = np.clip(robot.home, robot.lower, robot.upper)
    assert np.abs(calm - home).max() < 0.6 * robot.upper.max()
    assert [c for _, c in controls.log][:3] == ["energy down", "energy 1", "mirror"]


def test_finish_ends_at_home_at_rest(steered: tuple[Driver, Path, Controls], robot: RobotConfig) -> None:
    drive, path, _ = steered
    drive.run(2.0)
    assert drive.src.duration == float("inf")
    send(path, "finish")
    drive.run(0.5)
    end = drive.src.duration
    assert np.isfinite(end)
    tail = drive.run(max(0.0, end - drive.k / RATE) + 0.2)
    home = np.clip(robot.home, robot.lower, robot.upper)
    assert np.abs(tail[-1] - home).max() < 1e-3


@pytest.mark.parametrize("line", ["", "energy sideways", "hold now", "bpm fast", "dance!"])
def test_parse_command_refuses_with_one_line(line: str) -> None:
    with pytest.raises(UsageError):
        parse_command(line)


def test_the_key_panel_turns_keys_into_commands_and_draws_the_figures() -> None:
    import io
    import os
    import time

    from robodance.cli.live import KeyPanel

    controls = Controls()
    controls.figures = lambda: {
        "tempo": 96.0,
        "beat_phase": 0.25,
        "margin": 0.6,
        "worst_load": 0.5,
        "rate": 1.0,
    }
    r, w = os.pipe()
    out = io.StringIO()
    panel = KeyPanel(r, controls, out, period=0.01)
    try:
        os.write(w, b"+mhx0")
        deadline = time.monotonic() + 10.0  # wall-time bound for the panel thread
        while len(controls.log) < 4 and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        panel.close()
        os.close(w)
        os.close(r)
    assert [c for _, c in controls.log] == ["energy up", "mirror", "hold", "home"]  # x is no key
    s = controls.settings()
    assert s.energy == 4 and s.mirror and s.mode == "home"
    assert "tempo 96.0 BPM" in out.getvalue() and "look-ahead 0.60 s" in out.getvalue()
