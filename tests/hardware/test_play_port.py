"""``robodance play --port`` on the virtual bus, through the CLI: the whole path, every fault
(the robot ends safe, one clear error line, telemetry up to the fault) and every bad input
(exit 2, one line, servos untouched)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import serial

from robodance.backends.dynamixel.tables import Reg
from robodance.backends.vbus import VBus, parse_fault
from robodance.errors import BusError
from robodance.robot.choreo import Choreography, save_choreography
from robodance.robot.config import RobotConfig
from tests.conftest import assert_one_line_error

pytestmark = pytest.mark.xdist_group("serial")

Cli = Callable[..., tuple[int, str, str]]


def _untouched(vb: VBus) -> None:
    """Nothing was armed or configured: no torque change, no goal, factory Return Delay Time."""
    assert vb.torque_events == [] and vb.goal_writes == []
    assert all(s.get(Reg.RETURN_DELAY_TIME) == 250 for s in vb.bus.servos.values())


def _last_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err
    assert lines and lines[-1].startswith("robodance: error: "), err
    return lines[-1]


def _telemetry(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def test_play_completes_and_writes_telemetry_and_plot(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, timing=True)
    code, out, err = cli("play", dance_file(0.5), "--port", vb.port)
    assert code == 0, err
    assert "played 0.5 s of dance on robodancer (completed)" in out
    tel = sorted(Path("out").glob("sway-*.telemetry.npz"))
    png = sorted(Path("out").glob("sway-*.tracking.png"))
    assert len(tel) == 1 and len(png) == 1 and str(tel[0]) in out and png[0].stat().st_size > 1000
    a = _telemetry(tel[0])
    assert a["commanded"].shape == a["measured"].shape and len(a["t"]) > 40
    assert {"voltages", "temperatures", "currents", "velocities"} <= set(a)
    np.testing.assert_allclose(a["voltages"], 11.1, atol=0.05)
    # Hold policy: torque stays on at the final pose, the watchdog is disarmed.
    assert all(vb.torques().values())
    assert all(s.get(Reg.BUS_WATCHDOG) == 0 for s in vb.bus.servos.values())
    # The servos were configured as the config says.
    s = vb.servo(3)
    assert s.get(Reg.RETURN_DELAY_TIME) == 0 and s.get(Reg.OPERATING_MODE) == 3
    tmin, tmax = s.get(Reg.MIN_POSITION_LIMIT), s.get(Reg.MAX_POSITION_LIMIT)
    j = robot.joint("r_shoulder_pitch")
    assert tmin == pytest.approx(2048 + j.min * 4096 / (2 * np.pi), abs=1)
    assert tmax == pytest.approx(2048 + j.max * 4096 / (2 * np.pi), abs=1)
    assert s.get(Reg.PROFILE_VELOCITY) == int(np.ceil(j.max_speed / (0.229 * 2 * np.pi / 60)))


def test_telemetry_flags_choose_the_files(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot)
    code, _out, err = cli(
        "play", dance_file(0.3), "--port", vb.port, "--telemetry", "t.csv", "--plot", "p.png"
    )
    assert code == 0, err
    assert Path("t.csv").read_text().startswith("t,phase,cmd_neck_pan") and Path("p.png").exists()


def test_goal_equals_present_before_torque_on(
    robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path], cli: Cli
) -> None:
    pose = robot.home.copy()
    pose[0] = 0.4
    vb = make_vbus(robot, pose=pose)
    for s in vb.bus.servos.values():
        s.poke(Reg.GOAL_POSITION, 3500)  # a stale goal from some earlier program
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port)
    assert code == 0, err
    on = [e for e in vb.torque_events if e.on]
    assert len(on) == robot.num_joints
    for e in on:
        assert abs(e.goal - e.present) <= 1, e


def test_relax_policy_turns_torque_off(
    cli: Cli,
    robot: RobotConfig,
    make_vbus: Callable[..., VBus],
    dance_file: Callable[..., Path],
    tmp_path: Path,
) -> None:
    text = Path(robot.path).read_text().replace('stop_policy = "hold"', 'stop_policy = "relax"')  # type: ignore[arg-type]
    text = text.replace('mjcf = "robodancer.xml"', f'mjcf = "{Path(robot.path).parent / "robodancer.xml"}"')  # type: ignore[arg-type]
    text = text.replace('scene = "scene.xml"', f'scene = "{Path(robot.path).parent / "scene.xml"}"')  # type: ignore[arg-type]
    cfg = tmp_path / "relaxed.toml"
    cfg.write_text(text)
    vb = make_vbus(robot)
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port, "--robot", cfg)
    assert code == 0, err
    assert not any(vb.torques().values())


def test_second_run_keeps_holding_torque(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot)
    path = dance_file(0.3)
    assert cli("play", path, "--port", vb.port)[0] == 0
    n = len(vb.torque_events)
    code, _, err = cli("play", path, "--port", vb.port)
    assert code == 0, err
    assert len(vb.torque_events) == n  # settings already right: torque was never dropped
    assert "hold torque from an earlier run" not in err


def test_watchdog_is_armed_while_playing(robot: RobotConfig, make_vbus: Callable[..., VBus]) -> None:
    from robodance.backends.dynamixel.backend import DynamixelBackend
    from robodance.play import play
    from tests.hardware.conftest import dance

    vb = make_vbus(robot)
    seen: list[int] = []
    with DynamixelBackend(robot, vb.port) as be:
        play(dance(robot, 0.3), robot, be, on_tick=lambda *a: seen.append(vb.servo(5).get(Reg.BUS_WATCHDOG)))
    assert set(seen) == {5}  # 0.1 s in 20 ms units
    assert vb.servo(5).get(Reg.BUS_WATCHDOG) == 0


# --- faults ----------------------------------------------------------------------------------


def _fault_play(
    cli: Cli, vb: VBus, path: Path, state: str = "robot stopped (holding its pose)"
) -> tuple[str, dict[str, np.ndarray]]:
    code, _, err = cli("play", path, "--port", vb.port, "--telemetry", "t.npz", "--plot", "t.png")
    assert code == 2, err
    line = _last_error(err)
    assert f"{state}; telemetry in t.npz, plot in t.png" in line
    return line, _telemetry(Path("t.npz"))


def test_servo_dropping_out_mid_dance(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, faults=parse_fault("dropout:3@0.3"))
    line, tel = _fault_play(
        cli,
        vb,
        dance_file(1.5),
        "robot stopped (holding its pose) but for servo 3, which its Bus Watchdog stops",
    )
    assert "servo 3 (r_shoulder_pitch) went silent" in line and "check its cable and power" in line
    assert 0.2 < tel["t"][-1] < 1.0 and "went silent" in str(tel["event_text"][-1])
    others = [s for i, s in vb.bus.servos.items() if i != 3]
    assert all(s.torque and s.get(Reg.BUS_WATCHDOG) == 0 for s in others)  # holding, disarmed
    time.sleep(0.15)
    assert vb.servo(3).watchdog_tripped  # the silent one stopped by itself


def test_overload_alert_mid_dance(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, faults=parse_fault("overload:4@0.3"))
    line, tel = _fault_play(cli, vb, dance_file(1.5))
    assert "hardware error: servo 4 (r_shoulder_roll): overload (Hardware Error Status 0x20)" in line
    assert not vb.servo(4).torque  # its Shutdown turned it off
    assert all(s.torque for i, s in vb.bus.servos.items() if i != 4)
    assert tel["t"][-1] < 1.0


def test_low_input_voltage(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, faults=parse_fault("voltage:5.5@0.3"))
    line, _tel = _fault_play(cli, vb, dance_file(1.5))
    assert "input voltage out of range (Hardware Error Status 0x01)" in line
    assert all(vb.torques().values())
    # One fault on every servo is said once, with the IDs, not as ten "servo N (joint): ..." parts.
    ids = ", ".join(str(j.servo_id) for j in robot.joints)
    assert f"hardware error: input voltage out of range (Hardware Error Status 0x01) on servos {ids};" in line
    assert "r_shoulder_pitch" not in line and len(line) < 250, line


def test_adapter_unplugged_mid_dance(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, faults=parse_fault("unplug@0.3"))
    code, _, err = cli("play", dance_file(1.5), "--port", vb.port, "--telemetry", "t.npz", "--plot", "t.png")
    assert code == 2
    line = _last_error(err)
    assert "lost the serial port" in line and "unplugged" in line and "telemetry in t.npz" in line
    assert "could not reach the servos to stop them: their Bus Watchdog stops them" in line
    assert 0.2 < _telemetry(Path("t.npz"))["t"][-1] < 1.0
    time.sleep(0.2)
    assert all(s.watchdog_tripped for s in vb.bus.servos.values())  # every servo stopped by itself


def test_host_stall_trips_the_watchdogs(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot, faults=parse_fault("stall@0.3:3.0"))
    code, _, err = cli("play", dance_file(1.5), "--port", vb.port, "--telemetry", "t.npz")
    assert code == 2
    line = _last_error(err)
    assert "no servo answers on" in line and "any more" in line and "Bus Watchdog stops them" in line
    assert all(s.watchdog_tripped for s in vb.bus.servos.values())


@pytest.mark.parametrize("spec", ["crc:0.05", "timeout:0.03"])
def test_occasional_bad_packets_are_retried(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path], spec: str
) -> None:
    vb = make_vbus(robot, faults=parse_fault(spec))
    code, out, err = cli("play", dance_file(0.5), "--port", vb.port)
    assert code == 0, err
    assert "(completed)" in out


@pytest.mark.parametrize(
    ("spec", "needle"),
    [
        ("crc:1", "no servo answered on"),
        ("missing:3", "servo 3 (r_shoulder_pitch) did not answer on"),
    ],
)
def test_faults_at_connect_leave_the_servos_untouched(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path], spec: str,
    needle: str,
) -> None:  # fmt: skip
    vb = make_vbus(robot, faults=parse_fault(spec))
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port)
    assert code == 2
    assert needle in _last_error(err)
    _untouched(vb)


def test_hardware_error_before_start(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot)
    vb.servo(5).latch(0x20)
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port)
    assert code == 2
    assert_one_line_error(err, "hardware error before start: servo 5 (r_shoulder_yaw): overload", "--reboot")
    _untouched(vb)


# --- bad input ---------------------------------------------------------------------------------


def test_force_is_refused_on_hardware_even_for_a_feasible_dance(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot)
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port, "--force")
    assert code == 2
    assert_one_line_error(err, "--force is never allowed on hardware (--port)", "leave out --force")
    assert vb.bus.packets == 0  # refused before the port was opened
    assert not Path("out").exists()


@pytest.mark.parametrize(
    ("flag", "name", "needle"),
    [
        ("--plot", "x.jpg", "--plot x.jpg: this output is written as .png"),
        ("--telemetry", "t.txt", "--telemetry t.txt: this output is written as .npz; give a path ending in "
         ".npz or .csv"),
        ("--plot", "nodir/p.png", "--plot nodir/p.png: folder nodir does not exist"),
    ],
)  # fmt: skip
def test_bad_output_names_are_refused_before_the_bus_is_touched(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path], flag: str,
    name: str, needle: str,
) -> None:  # fmt: skip
    vb = make_vbus(robot)
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port, flag, name)
    assert code == 2
    assert_one_line_error(err, needle)
    assert vb.bus.packets == 0
    assert not Path(name).exists() and not Path("out").exists()


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (("--record", "v.mp4"), "--record: only with --sim; leave it out"),
        (
            ("--size", "320x240", "--side-by-side"),
            "--side-by-side and --size: only with --sim; leave them out",
        ),
    ],
)
def test_simulation_flags_are_refused_with_port(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path],
    flags: tuple[str, ...], needle: str,
) -> None:  # fmt: skip
    """A flag that would do nothing on hardware is a mistake to say, not to ignore."""
    vb = make_vbus(robot)
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port, *flags)
    assert code == 2
    assert_one_line_error(err, needle)
    assert vb.bus.packets == 0
    assert not Path("v.mp4").exists() and not Path("out").exists()


def test_baud_is_refused_in_simulation(cli: Cli, dance_file: Callable[..., Path]) -> None:
    code, _, err = cli("play", dance_file(0.3), "--sim", "--baud", "57600")
    assert code == 2
    assert_one_line_error(err, "--baud: only with --port; leave it out")


def test_port_that_does_not_exist(cli: Cli, dance_file: Callable[..., Path]) -> None:
    code, _, err = cli("play", dance_file(0.3), "--port", "/dev/ttyNOPE7")
    assert code == 2
    assert_one_line_error(err, "serial port /dev/ttyNOPE7 does not exist")


def test_busy_port(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    vb = make_vbus(robot)
    other = serial.Serial(vb.port, exclusive=True)
    try:
        code, _, err = cli("play", dance_file(0.3), "--port", vb.port)
    finally:
        other.close()
    assert code == 2
    assert_one_line_error(err, f"serial port {vb.port} is busy")
    _untouched(vb)


@pytest.mark.parametrize("baud", ["4500000", "12345"])
def test_baud_the_adapter_rejects(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path], baud: str
) -> None:
    vb = make_vbus(robot)
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port, "--baud", baud)
    assert code == 2
    assert_one_line_error(err, f"baud {baud} is not one the Dynamixel SDK can set")
    _untouched(vb)


def test_id_answering_as_another_model(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], dance_file: Callable[..., Path]
) -> None:
    joints = tuple(
        dataclasses.replace(j, servo_model="XM430-W350") if j.servo_id == 3 else j for j in robot.joints
    )
    vb = make_vbus(dataclasses.replace(robot, joints=joints))
    code, _, err = cli("play", dance_file(0.3), "--port", vb.port)
    assert code == 2
    assert_one_line_error(
        err, "servo 3 (r_shoulder_pitch) answers as XM430-W350 (model 1020)", "says XL430-W250 (model 1060)"
    )
    _untouched(vb)


def test_choreography_for_another_robot(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], tmp_path: Path
) -> None:
    from tests.hardware.conftest import dance

    d = dance(robot, 0.3)
    path = tmp_path / "other.chor.json"
    save_choreography(path, Choreography("marionette", d.joints, d.positions, d.fps))
    vb = make_vbus(robot)
    code, _, err = cli("play", path, "--port", vb.port, "--robot", "robodancer")
    assert code == 2
    assert_one_line_error(err, "choreography is for robot 'marionette', not 'robodancer'")
    _untouched(vb)


def test_backend_clamps_every_goal_itself(robot: RobotConfig, make_vbus: Callable[..., VBus]) -> None:
    """Defence in depth: even called directly (no play loop, no CommandLimiter), the backend
    never sends a goal outside the joint limits."""
    from robodance.backends.dynamixel.backend import DynamixelBackend

    vb = make_vbus(robot)
    with DynamixelBackend(robot, vb.port) as be:
        be.arm(robot.home)
        n = len(vb.goal_writes)
        be.send(np.full(robot.num_joints, 10.0))
        be.send(np.full(robot.num_joints, -10.0))
        m = len(vb.goal_writes)
        with pytest.raises(BusError, match="refusing to send goal"):
            be.send(np.full(robot.num_joints, np.nan))
        assert len(vb.goal_writes) == m
    sent = vb.goal_writes[n:]
    assert len(sent) >= 2 * robot.num_joints
    for w in sent:
        k = [j.servo_id for j in robot.joints].index(w.servo_id)
        assert be.min_ticks[k] <= w.ticks <= be.max_ticks[k] and w.accepted
