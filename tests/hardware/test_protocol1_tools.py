"""``robodance doctor`` and ``robodance calibrate`` on Protocol 1.0 servos (AX-12A) on the virtual
1.0 bus: the same checks as for the X series where the servos have them, the status packets'
error bits where they have no Hardware Error Status, and the missing Bus Watchdog said."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import pytest

from robodance.backends.dynamixel.tables import Reg
from robodance.backends.vbus.protocol1 import VBus1
from robodance.robot.config import RobotConfig, load_robot
from tests.conftest import assert_one_line_error

Cli = Callable[..., tuple[int, str, str]]
AX_ROBOT = Path(__file__).resolve().parents[2] / "examples" / "robots" / "robodancer-ax12.toml"

pytestmark = pytest.mark.usefixtures("sdk_slack")


@pytest.fixture(scope="module")
def ax_robot() -> RobotConfig:
    return load_robot(AX_ROBOT)


def test_doctor_on_a_healthy_protocol1_bus_warns_of_the_missing_watchdog(
    cli: Cli, ax_robot: RobotConfig, make_vbus1: Callable[..., VBus1]
) -> None:
    vb = make_vbus1(ax_robot)
    n = len(ax_robot.joints)
    code, out, err = cli("doctor", "--port", vb.port, "--robot", AX_ROBOT)
    assert code == 0, err
    # the factory Return Delay (500 µs) costs a wait per read: said, with its cost
    assert "return delay 500 µs, not the config's 0 µs: replies wait 5.0 ms per round of reads" in out
    for s in vb.bus.servos.values():
        s.poke(Reg.RETURN_DELAY_TIME, 0)
    code, out, err = cli("doctor", "--port", vb.port, "--robot", AX_ROBOT)
    assert code == 0, err
    first = ax_robot.joints[0]
    assert f"ok    servo {first.servo_id} ({first.name}): AX-12A firmware 24, 11.1 V, 32 °C" in out
    assert sum(ln.startswith("ok    servo") for ln in out.splitlines()) == n
    assert "WARN  host stall: Protocol 1.0 servos have no Bus Watchdog" in out
    assert out.strip().endswith("healthy (1 warning(s))")


def test_doctor_reads_protocol1_faults_from_the_status_packets(
    cli: Cli, ax_robot: RobotConfig, make_vbus1: Callable[..., VBus1]
) -> None:
    vb = make_vbus1(ax_robot)
    for s in vb.bus.servos.values():
        s.poke(Reg.RETURN_DELAY_TIME, 0)
    hot, low, off = (ax_robot.joints[k] for k in (1, 2, 3))
    vb.servo(hot.servo_id).temperature = 80.0  # over its 70 °C limit: the overheating bit
    vb.servo(low.servo_id).voltage = 5.0  # under its 6 V limit: the input voltage bit
    vb.servo(off.servo_id).poke(Reg.SHUTDOWN, 0)  # would not cut torque on overload / overheating
    code, out, _ = cli("doctor", "--port", vb.port, "--robot", AX_ROBOT)
    assert code == 1
    assert f"FAIL  servo {hot.servo_id} ({hot.name})" in out
    assert "hardware error: overheating (0x04); power-cycle it" in out
    assert (
        f"FAIL  servo {low.servo_id} ({low.name})" in out and "input voltage 5.0 V outside its limits" in out
    )
    assert f"WARN  servo {off.servo_id} ({off.name})" in out and "Shutdown (18) is 0x00" in out
    # --reboot cannot help: there is no REBOOT in Protocol 1.0
    code, out, _ = cli("doctor", "--port", vb.port, "--robot", AX_ROBOT, "--reboot")
    assert code == 1 and "Protocol 1.0 servos have no REBOOT; power-cycle it" in out


def test_calibrate_from_current_pose_on_protocol1(
    cli: Cli, ax_robot: RobotConfig, make_vbus1: Callable[..., VBus1]
) -> None:
    vb = make_vbus1(ax_robot)
    ticks = [400 + 25 * k for k in range(len(ax_robot.joints))]
    for j, t in zip(ax_robot.joints, ticks, strict=True):
        vb.servo(j.servo_id).pos = float(t)
    code, out, err = cli(
        "calibrate", "--port", vb.port, "--robot", AX_ROBOT, "--from-current-pose", "-o", "ax.toml"
    )
    assert code == 0, err
    cal = load_robot("ax.toml")
    assert cal.bus.protocol == 1
    # The robot stood in its home pose: zero = ticks - direction · home · 1228.8 / 2π (AX-12A units).
    want = [
        round(t - j.direction * j.home * 1228.8 / (2 * math.pi))
        for t, j in zip(ticks, ax_robot.joints, strict=True)
    ]
    assert [j.zero_offset for j in cal.joints] == want
    assert f"calibrated {len(ticks)} joint(s)" in out
    assert not any(vb.torques().values())  # torque stayed off


def test_calibrate_jog_is_refused_on_protocol1(
    cli: Cli, ax_robot: RobotConfig, make_vbus1: Callable[..., VBus1]
) -> None:
    vb = make_vbus1(ax_robot)
    code, _, err = cli("calibrate", "--port", vb.port, "--robot", AX_ROBOT, "--jog", "-o", "ax.toml")
    assert code == 2
    assert_one_line_error(err, "--jog is for servos that report no position")
    assert not Path("ax.toml").exists()
