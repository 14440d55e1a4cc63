"""How faults are reported (issue 10, section 2): a short line for one fault on many servos,
noise told apart from silence, and the record kept whatever happens (a fault while arming, a
second Ctrl-C just after the first). SIGTERM's exit status is tested beside Ctrl-C's in
test_subprocess.py."""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from robodance.backends.vbus import VBus, parse_fault
from robodance.play import summarize_errors
from robodance.robot.config import RobotConfig
from tests.hardware.test_subprocess import armed_play

pytestmark = pytest.mark.xdist_group("serial")

Cli = Callable[..., tuple[int, str, str]]


def _last_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err
    assert lines and lines[-1].startswith("robodance: error: "), err
    return lines[-1]


def test_second_ctrl_c_just_after_the_first_keeps_telemetry_and_plot(
    robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, timing=True)
    p = armed_play(vb, dance_file(4.0))
    p.send_signal(signal.SIGINT)
    time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Traceback" not in err
    with np.load("t.npz") as z:
        assert len(z["t"]) > 10 and str(z["event_text"][-1]) in ("interrupted", "aborted")
    assert Path("t.png").stat().st_size > 1000
    assert all(vb.torques().values())
    assert all(not s.watchdog_tripped for s in vb.bus.servos.values())


def test_summarize_errors_keeps_distinct_faults() -> None:
    one = ["servo 4 (r_shoulder_roll): overload (Hardware Error Status 0x20)"]
    assert summarize_errors(one) == one[0]
    mixed = [f"servo {i} (j{i}): input voltage out of range (Hardware Error Status 0x01)" for i in (1, 2, 5)]
    mixed.insert(1, "servo 7 (j7): overheating (Hardware Error Status 0x04)")
    assert summarize_errors(mixed) == (
        "input voltage out of range (Hardware Error Status 0x01) on servos 1, 2, 5; "
        "servo 7 (j7): overheating (Hardware Error Status 0x04)"
    )


def test_corrupted_replies_are_reported_as_noise_not_silence(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, faults=parse_fault("crc:0.15"))
    code, _, err = cli("play", dance_file(20.0), "--port", vb.port, "--telemetry", "t.npz", "--plot", "t.png")
    assert code == 2
    line = _last_error(err)
    assert "arrived corrupted" in line and "failed their checksum" in line and "noise" in line
    assert "went silent" not in line and "check its cable and power" not in line
    assert "robot stopped (holding its pose)" in line and "telemetry in t.npz" in line


def test_a_silent_servo_is_still_called_silent(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    """Occasional corruption (1 %, retried) does not turn a real dropout into "noise"."""
    vb = make_vbus(robot, faults=parse_fault("dropout:3@0.3").merge(parse_fault("crc:0.01")))
    code, _, err = cli("play", dance_file(1.5), "--port", vb.port, "--telemetry", "t.npz")
    assert code == 2
    line = _last_error(err)
    assert "servo 3 (r_shoulder_pitch) went silent" in line and "corrupted" not in line


@pytest.mark.parametrize("spec", ["dropout:3@0", "unplug@0"])
def test_a_fault_at_torque_on_still_writes_the_telemetry(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path], spec: str
) -> None:
    vb = make_vbus(robot, faults=parse_fault(spec))
    code, _, err = cli("play", dance_file(1.5), "--port", vb.port, "--telemetry", "t.npz", "--plot", "t.png")
    assert code == 2
    line = _last_error(err)
    assert "telemetry in t.npz" in line
    with np.load("t.npz") as z:
        assert len(z["event_text"]) >= 1  # the fault, at the moment it happened
        fault = str(z["event_text"][-1])
    assert fault and fault in line
