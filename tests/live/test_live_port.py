"""``robodance live --port`` on the virtual bus: the same live dance on (emulated) servos, through
the same play loop; a servo that drops out stops it by the stop policy, the recording kept."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robodance.backends.dynamixel.tables import Reg
from robodance.backends.vbus import VBus, parse_fault
from robodance.robot.choreo import load_choreography
from robodance.robot.config import RobotConfig
from robodance.robot.feasibility import check_feasibility
from robodance.telemetry import PHASES

# sdk_slack: a loaded host descheduling the bus threads is not a lost servo (tests/sdk_slack.py).
pytestmark = [pytest.mark.xdist_group("serial"), pytest.mark.usefixtures("sdk_slack")]

Cli = Callable[..., tuple[int, str, str]]


def _npz(path: Path) -> dict[str, Any]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_live_on_the_virtual_bus_records_a_checked_dance(
    cli: Cli, loose_robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    robot = loose_robot
    vb = make_vbus(robot)
    code, out, err = cli("live", "--port", vb.port, "--robot", robot.path, "--seconds", "6", "--record",
                         "p.chor.json", "--telemetry", "p.npz", "--plot", "p.png")  # fmt: skip
    assert code == 0, err
    assert "(completed)" in out and "0 unchecked" in out
    tel = _npz(Path("p.npz"))
    assert np.all(tel["series_dance_t"] <= tel["series_checked_until"] + 1e-9)
    assert len(tel["series_dance_t"]) == 1 + int(np.sum(tel["phase"] == PHASES.index("dance")))
    assert len(tel["periods"]) > 0  # played in real time, on the bus's clock
    chor = load_choreography("p.chor.json")
    assert chor.duration >= 6.0 and check_feasibility(chor, robot).ok
    assert all(vb.torques().values())  # hold policy: torque stays on at the end
    assert Path("p.png").exists()


def test_a_servo_dropping_out_stops_the_live_dance_and_keeps_the_recording(
    cli: Cli, loose_robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    robot = loose_robot
    vb = make_vbus(robot, faults=parse_fault("dropout:3@2.0"))
    code, _, err = cli("live", "--port", vb.port, "--robot", robot.path, "--record", "f.chor.json",
                       "--telemetry", "f.npz", "--plot", "f.png")  # fmt: skip
    assert code == 2, err
    line = [ln for ln in err.splitlines() if ln.strip()][-1]
    assert line.startswith("robodance: error: ") and "Traceback" not in err
    assert (
        "servo 3 (r_shoulder_pitch) went silent" in line
        and "recording up to the fault in f.chor.json" in line
    )
    tel = _npz(Path("f.npz"))
    assert "went silent" in str(tel["event_text"][-1])
    chor = load_choreography("f.chor.json")
    assert chor.num_frames > 10
    others = [s for i, s in vb.bus.servos.items() if i != 3]
    assert all(s.torque and s.get(Reg.BUS_WATCHDOG) == 0 for s in others)  # holding, disarmed
