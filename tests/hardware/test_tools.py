"""``robodance scan``, ``doctor``, ``calibrate`` and ``vbus`` against the virtual bus."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from robodance.backends.dynamixel.common import latency_timer
from robodance.backends.dynamixel.tables import Reg
from robodance.backends.vbus import VBus
from robodance.robot.config import RobotConfig, load_robot
from tests.conftest import assert_one_line_error

pytestmark = pytest.mark.xdist_group("serial")

Cli = Callable[..., tuple[int, str, str]]


# --- scan -----------------------------------------------------------------------------------


def test_scan_lists_ids_models_firmware_and_drafts_a_config(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    vb = make_vbus(robot)
    code, out, err = cli("scan", "--port", vb.port, "--baud", "1000000", "--draft-config", "mine.toml")
    assert code == 0, err
    rows = [ln.split() for ln in out.splitlines() if ln.strip()[:1].isdigit()]
    assert [int(r[0]) for r in rows] == [j.servo_id for j in robot.joints]
    assert all(r[1:5] == ["XL430-W250", "1060", "46", "1000000"] for r in rows)
    assert "found 10 servo(s)" in out
    drafted = load_robot("mine.toml")
    assert drafted.name == "mine" and [j.servo_id for j in drafted.joints] == list(range(1, 11))
    assert drafted.bus.baud == 1_000_000 and drafted.joints[0].servo_model == "XL430-W250"
    assert "MEASURE" in Path("mine.toml").read_text()


def test_scan_ids_and_all_bauds_find_factory_servos(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    vb = make_vbus(robot, baud=57600)  # servos fresh from the factory
    code, out, _ = cli("scan", "--port", vb.port, "--baud", "1000000", "--ids", "1-3")
    assert code == 1 and "no servo answered" in out and "--all-bauds" in out
    code, out, err = cli("scan", "--port", vb.port, "--all-bauds", "--ids", "1,2,12")
    assert code == 0, err
    assert "found 2 servo(s)" in out and out.count("57600") >= 2


def test_scan_never_overwrites_a_config_unless_told(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    vb = make_vbus(robot)
    Path("mine.toml").write_text("# my calibrated robot\n")
    code, out, err = cli("scan", "--port", vb.port, "--draft-config", "mine.toml")
    assert code == 2 and out == ""
    assert_one_line_error(
        err, "mine.toml: exists", "choose another --draft-config name, or add --overwrite to replace it"
    )
    assert Path("mine.toml").read_text() == "# my calibrated robot\n"
    assert vb.bus.packets == 0  # refused before scanning
    code, out, err = cli("scan", "--port", vb.port, "--baud", "1000000", "--draft-config", "mine.toml",
                         "--overwrite")  # fmt: skip
    assert code == 0, err
    assert load_robot("mine.toml").name == "mine" and "wrote a draft robot config to mine.toml" in out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--ids", "0-300"], "IDs run from 0 to 252"),
        (["--ids", "x"], "expected IDs like 0-20"),
        (["--baud", "1000000", "--all-bauds"], "not both"),
        (["--draft-config", "x.json"], "writes a .toml robot config"),
        (["--overwrite"], "--overwrite applies to --draft-config"),
    ],
)
def test_scan_bad_arguments(cli: Cli, args: list[str], needle: str) -> None:
    code, _, err = cli("scan", "--port", "/dev/null", *args)
    assert code == 2
    assert_one_line_error(err, needle)


def test_scan_missing_port(cli: Cli) -> None:
    code, _, err = cli("scan", "--port", "/dev/ttyNOPE3")
    assert code == 2
    assert_one_line_error(err, "serial port /dev/ttyNOPE3 does not exist")


# --- doctor ---------------------------------------------------------------------------------


def test_doctor_healthy_then_a_fault_then_reboot(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    vb = make_vbus(robot)
    for s in vb.bus.servos.values():
        s.poke(Reg.RETURN_DELAY_TIME, 0)
    code, out, err = cli("doctor", "--port", vb.port, "--robot", "robodancer")
    assert code == 0, err
    assert "no USB latency timer applies" in out and out.strip().endswith("healthy")
    assert "ok    servo 3 (r_shoulder_pitch): XL430-W250 firmware 46, 11.1 V" in out
    vb.servo(4).latch(0x20)
    vb.silence(7)
    code, out, _ = cli("doctor", "--port", vb.port, "--robot", "robodancer")
    assert code == 1
    assert "FAIL  servo 4 (r_shoulder_roll)" in out and "hardware error: overload (0x20)" in out
    assert "FAIL  servo 7 (l_shoulder_pitch): no answer" in out and "2 problem(s)" in out
    assert out.splitlines()[-1] == (
        f"servo 7 did not answer on {vb.port} at 1000000 baud (servos 1-6, 8-10 did): check its cable "
        f"and power, and ID and baud with `robodance scan --port {vb.port} --all-bauds`"
    )
    vb.bus.silent.clear()
    code, out, _ = cli("doctor", "--port", vb.port, "--robot", "robodancer", "--reboot")
    assert code == 0 and "cleared by REBOOT" in out
    assert vb.servo(4).hardware_error == 0


def test_doctor_warns_about_the_factory_return_delay_and_voltage(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    vb = make_vbus(robot)
    vb.set_voltage(9.0)
    code, out, _ = cli("doctor", "--port", vb.port, "--robot", "robodancer")
    assert code == 0
    lines = [ln for ln in out.splitlines() if ln.startswith("WARN  servo")]
    assert len(lines) == 10 and out.strip().endswith("healthy (10 warning(s))")
    assert all(ln.count("return delay") == 1 for ln in lines)  # said once, with its cost and fix
    assert (
        "return delay 500 µs, not the config's 0 µs: replies wait 5.0 ms per Sync Read of the 10 servos; "
        "the next play writes the config's value" in lines[0]
    )
    assert "far from the recommended 11.1 V" in out


@pytest.mark.parametrize(
    ("how", "hint"),
    [
        ("baud", "no servo answered on {port} at 1000000 baud (expected IDs 1-10): check the servo power "
                 "supply and the cable, or find their IDs and baud with "
                 "`robodance scan --port {port} --all-bauds`"),
        ("ids", "none of the expected IDs 1-10 answered on {port} at 1000000 baud, but ID(s) 21-30 did: "
                "is --robot right? see every servo's ID and baud with `robodance scan --port {port} --all-bauds`"),
        ("model", "servos 3, 5 answer as another model than"),
    ],
)  # fmt: skip
def test_doctor_sums_up_what_the_failures_share(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], how: str, hint: str
) -> None:
    """The wrong baud, another robot's IDs, other models: one hint after the summary, once."""
    import dataclasses

    if how == "baud":
        vb = make_vbus(robot, baud=57600)
    elif how == "ids":
        joints = tuple(dataclasses.replace(j, servo_id=j.servo_id + 20) for j in robot.joints)
        vb = make_vbus(dataclasses.replace(robot, joints=joints))
    else:
        joints = tuple(
            dataclasses.replace(j, servo_model="XM430-W350") if j.servo_id in (3, 5) else j
            for j in robot.joints
        )
        vb = make_vbus(dataclasses.replace(robot, joints=joints))
    code, out, _ = cli("doctor", "--port", vb.port, "--robot", "robodancer")
    assert code == 1
    lines = out.splitlines()
    want = hint.format(port=vb.port)
    assert lines[-1].startswith(want) and sum(want in ln for ln in lines) == 1
    assert lines[-2].endswith("warning(s)") and "problem(s)" in lines[-2]


def test_latency_timer_of_an_ftdi_adapter(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import robodance.backends.dynamixel.common as common

    (tmp_path / "ttyUSB0").mkdir()
    (tmp_path / "ttyUSB0" / "latency_timer").write_text("16\n")
    monkeypatch.setattr(common, "SYSFS_USB_SERIAL", tmp_path)
    lat = latency_timer("/dev/ttyUSB0")
    assert lat.ms == 16 and lat.kind == "ftdi" and lat.max_rate_hz == 56
    text = lat.advice()
    assert "caps the control loop at about 56 Hz" in text
    assert f"echo 1 | sudo tee {tmp_path}/ttyUSB0/latency_timer" in text and "udev" in text
    (tmp_path / "ttyUSB0" / "latency_timer").write_text("1\n")
    assert latency_timer("/dev/ttyUSB0").advice() == "latency timer 1 ms: good"
    assert latency_timer("/dev/ttyACM0").kind == "acm"


# --- calibrate ------------------------------------------------------------------------------


def test_calibrate_from_current_pose_keeps_comments(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    vb = make_vbus(robot)
    for k, s in enumerate(vb.bus.servos.values()):
        s.poke(Reg.PRESENT_POSITION, 2000 + 10 * k)
    code, out, err = cli(
        "calibrate", "--port", vb.port, "--robot", "robodancer", "--from-current-pose", "-o", "cal.toml"
    )
    assert code == 0, err
    cal = load_robot("cal.toml")
    # The robot stood in its home pose: zero = ticks - direction · home · 4096 / 2π.
    want = [
        round(2000 + 10 * k - j.direction * j.home * 4096 / (2 * np.pi)) for k, j in enumerate(robot.joints)
    ]
    assert [j.zero_offset for j in cal.joints] == want
    assert [j.direction for j in cal.joints] == [j.direction for j in robot.joints]
    text = Path("cal.toml").read_text()
    assert "# XL430-W250: 4096 ticks/rev" in text  # the user's comments survive
    assert cal.mjcf is not None and cal.mjcf.exists()  # relative paths follow the copy
    assert "calibrated 10 joint(s) of robodancer into cal.toml" in out
    assert not any(vb.torques().values())


def test_calibrate_interactive(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], monkeypatch: pytest.MonkeyPatch
) -> None:
    import robodance.cli.hardware as hw

    vb = make_vbus(robot)
    prompts: list[str] = []

    def answer(text: str) -> str:  # the "user" moves the joint the prompt names
        prompts.append(text)
        joint = "neck_pan" if "neck_pan" in text else "r_elbow" if "r_elbow" in text else None
        if joint is None:
            return ""
        s = vb.servo(robot.joint(joint).servo_id)
        if "ZERO" in text:
            s.poke(Reg.PRESENT_POSITION, 1500)
        elif "POSITIVE" in text:
            s.poke(Reg.PRESENT_POSITION, 1500 + (300 if joint == "neck_pan" else -300))
        return ""

    monkeypatch.setattr(hw, "_input", answer)
    code, _out, err = cli(
        "calibrate", "--port", vb.port, "--robot", "robodancer", "--joint", "neck_pan", "--joint", "r_elbow",
        "-o", "cal.toml",
    )  # fmt: skip
    assert code == 0, err
    cal = load_robot("cal.toml")
    assert (cal.joint("neck_pan").zero_offset, cal.joint("neck_pan").direction) == (1500, 1)
    assert (cal.joint("r_elbow").zero_offset, cal.joint("r_elbow").direction) == (1500, -1)
    assert cal.joint("neck_tilt").zero_offset == robot.joint("neck_tilt").zero_offset
    assert any("moved 26°" in p for p in prompts)


def test_calibrate_refuses_a_joint_that_does_not_move(
    cli: Cli, robot: RobotConfig, make_vbus: Callable[..., VBus], monkeypatch: pytest.MonkeyPatch
) -> None:
    import robodance.cli.hardware as hw

    vb = make_vbus(robot)
    monkeypatch.setattr(hw, "_input", lambda text: "")
    code, _, err = cli(
        "calibrate", "--port", vb.port, "--robot", "robodancer", "--joint", "neck_pan", "-o", "c.toml"
    )
    assert code == 2
    assert_one_line_error(err, "joint neck_pan (servo 1) did not move: calibration not written")
    assert not Path("c.toml").exists()


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ([], "robodancer is a built-in robot: give -o my_robot.toml"),
        (["-o", "x.yaml"], "written as .toml"),
        (["--joint", "nose", "-o", "x.toml"], "has no joint 'nose'"),
        (["--from-current-pose", "--joint", "neck_pan", "-o", "x.toml"], "leave out --joint"),
    ],
)
def test_calibrate_bad_arguments(cli: Cli, args: list[str], needle: str) -> None:
    code, _, err = cli("calibrate", "--port", "/dev/null", "--robot", "robodancer", *args)
    assert code == 2
    assert_one_line_error(err, needle)


# --- vbus -----------------------------------------------------------------------------------


def _vbus_process(*args: str) -> tuple[subprocess.Popen[str], str]:
    p = subprocess.Popen(
        [sys.executable, "-m", "robodance", "vbus", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert p.stdout is not None
    line = p.stdout.readline()
    assert line.startswith("vbus: "), p.stderr.read() if p.stderr else line
    return p, line.split(": ", 1)[1].strip()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_vbus_command_serves_a_linked_pty(cli: Cli, tmp_path: Path, sig: int) -> None:
    link = tmp_path / "ttyDXL"
    p, port = _vbus_process("--robot", "robodancer", "--link", str(link), "--no-timing")
    try:
        assert port == str(link) and link.is_symlink()
        code, out, err = cli("scan", "--port", link, "--baud", "1000000", "--ids", "1-3")
        assert code == 0 and "found 3 servo(s)" in out, err
    finally:
        p.send_signal(sig)  # Ctrl-C (or a service manager's SIGTERM) ends the bus cleanly
        out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    assert "vbus: served" in out and not link.exists()


def test_vbus_sim_twin_plays_a_dance(cli: Cli, dance_file: Callable[..., Path]) -> None:
    p, port = _vbus_process("--robot", "robodancer", "--sim", "--seconds", "120")
    try:
        time.sleep(0.1)
        code, _out, err = cli("play", dance_file(0.6), "--port", port, "--telemetry", "t.npz")
    finally:
        p.terminate()
        p.communicate(timeout=60)
    assert code == 0, err
    with np.load("t.npz") as z:
        err_max = float(np.abs(z["measured"] - z["commanded"]).max())
    assert err_max < 0.2  # the simulated arms follow the bus, with the actuators' lag


def test_vbus_bad_fault(cli: Cli) -> None:
    code, _, err = cli("vbus", "--fault", "explode@2")
    assert code == 2
    assert_one_line_error(err, "--fault 'explode@2': not understood", "valid: missing:ID")
