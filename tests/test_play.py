from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from robodance.errors import BusError, ChoreographyError, InfeasibleError
from robodance.play import play
from robodance.robot.choreo import Choreography
from robodance.robot.config import load_robot
from robodance.telemetry import Telemetry
from tests.fakes import FakeBackend

ROBOT = load_robot("robodancer")
DT = 1.0 / ROBOT.control_rate


def _dance(seconds: float = 1.0, fps: float = 30.0, amp: float = 0.4) -> Choreography:
    t = np.arange(int(seconds * fps)) / fps
    mid = (ROBOT.lower + ROBOT.upper) / 2
    q = mid + amp * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.ones(ROBOT.num_joints)
    return Choreography(ROBOT.name, ROBOT.joint_names, q, fps, source={"test": True})


def test_plays_whole_dance_with_ramp_first() -> None:
    chor = _dance()
    be = FakeBackend(ROBOT)
    tel = Telemetry(ROBOT.joint_names)
    rep = play(chor, ROBOT, be, telemetry=tel)
    assert rep.completed and rep.stop_reason == "completed"
    assert be.calls[0] == "arm" and be.calls[-1] == f"stop:{ROBOT.stop_policy}"
    a = tel.arrays()
    ramp = a["phase"] == 0
    assert ramp.sum() > 0 and a["phase"][0] == 0
    # The ramp never moves a joint faster than ramp_speed.
    steps = np.abs(np.diff(np.vstack([ROBOT.home, a["commanded"][ramp]]), axis=0))
    assert steps.max() <= ROBOT.ramp_speed * DT + 1e-9
    dance_ticks = (a["phase"] == 1).sum()
    assert dance_ticks == int(chor.duration / DT + 1e-9) + 1  # ticks at k·dt <= duration
    assert rep.dance_time == pytest.approx(chor.duration, abs=DT)
    # Tracking follows the commands closely with lag compensation on a 30 ms servo.
    assert rep.tracking_rms.max() < 0.05


def test_every_command_within_limits_and_speed() -> None:
    q = np.tile(np.linspace(-10, 10, 20)[:, None], (1, ROBOT.num_joints))  # wildly out of range
    chor = Choreography(ROBOT.name, ROBOT.joint_names, q, 30.0)
    be = FakeBackend(ROBOT)
    play(chor, ROBOT, be)
    sent = np.array(be.sent)
    assert np.all(sent >= ROBOT.lower) and np.all(sent <= ROBOT.upper)
    steps = np.abs(np.diff(np.vstack([ROBOT.home, sent]), axis=0))
    assert np.all(steps <= ROBOT.max_speed * DT + 1e-9)


def test_lag_compensation_leads_commands() -> None:
    chor = _dance()
    t_lag = ROBOT.servo_lag
    tel_on, tel_off = Telemetry(ROBOT.joint_names), Telemetry(ROBOT.joint_names)
    play(chor, ROBOT, FakeBackend(ROBOT), telemetry=tel_on)
    play(chor, ROBOT, FakeBackend(ROBOT), telemetry=tel_off, lag_compensation=False)
    a_on, a_off = tel_on.arrays(), tel_off.arrays()
    on = a_on["commanded"][a_on["phase"] == 1][:, 0]
    off = a_off["commanded"][a_off["phase"] == 1][:, 0]
    k = round(t_lag / DT)
    np.testing.assert_allclose(on[10:50], off[10 + k : 50 + k], atol=1e-9)


def test_bus_fault_stops_and_keeps_telemetry() -> None:
    be = FakeBackend(ROBOT, fail_after=40)
    tel = Telemetry(ROBOT.joint_names)
    with pytest.raises(BusError, match="servo 3 went silent"):
        play(_dance(), ROBOT, be, telemetry=tel)
    assert be.stopped == ROBOT.stop_policy
    assert len(tel) == 40 and tel.events[-1][1] == "servo 3 went silent"


def test_hardware_error_in_state_stops() -> None:
    be = FakeBackend(ROBOT, error_after=20)
    with pytest.raises(BusError, match="hardware error: servo 4: overload"):
        play(_dance(), ROBOT, be)
    assert be.stopped == ROBOT.stop_policy


def test_sigint_requests_a_clean_stop() -> None:
    be = FakeBackend(ROBOT)
    tel = Telemetry(ROBOT.joint_names)

    def on_tick(t: float, cmd: np.ndarray, state: object) -> None:
        if t == pytest.approx(0.5):
            os.kill(os.getpid(), signal.SIGINT)

    # What the handler was before (Python's default, or SIG_IGN in a process started in the
    # background by a non-interactive shell, as `cmd &` does): play must put it back.
    before = signal.getsignal(signal.SIGINT)
    rep = play(_dance(3.0), ROBOT, be, telemetry=tel, on_tick=on_tick)
    assert not rep.completed and rep.stop_reason == "interrupted"
    assert be.stopped == ROBOT.stop_policy
    assert tel.events == [(pytest.approx(0.51), "interrupted")]
    assert signal.getsignal(signal.SIGINT) is before


def test_refuses_far_out_of_limit_start_before_arming() -> None:
    start = ROBOT.home.copy()
    start[0] = ROBOT.upper[0] + 1.0
    be = FakeBackend(ROBOT, start=start)
    with pytest.raises(InfeasibleError, match="neck_pan"):
        play(_dance(), ROBOT, be)
    assert "arm" not in be.calls and not be.sent


def test_wrong_joint_set_refused() -> None:
    chor = Choreography(ROBOT.name, ("a", "b"), np.zeros((3, 2)), 30.0)
    be = FakeBackend(ROBOT)
    with pytest.raises(ChoreographyError, match="choreography has 2 joints, robot has 10"):
        play(chor, ROBOT, be)
    assert not be.calls


def test_go_home_and_telemetry_files(tmp_path: os.PathLike[str]) -> None:
    tel = Telemetry(ROBOT.joint_names)
    be = FakeBackend(ROBOT)
    play(_dance(0.5), ROBOT, be, telemetry=tel, go_home=True)
    a = tel.arrays()
    assert a["phase"][-1] == 2
    np.testing.assert_allclose(a["commanded"][-1], ROBOT.home)
    npz = tel.save("t.npz")
    csv = tel.save("t.csv")
    png = tel.plot("t.png")
    back = np.load(npz)
    np.testing.assert_allclose(back["commanded"], a["commanded"])
    assert csv.read_text().splitlines()[0].startswith("t,phase,cmd_neck_pan")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
