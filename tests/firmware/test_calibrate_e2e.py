"""``robodance calibrate`` on the RD-PWM12 board in simavr: the hand-moved modes refuse (hobby
servos report no position), and the jog mode, driven by a scripted key stream, stores the pulse
map and the safe range on the board and in the config."""

from __future__ import annotations

import math
import shutil
import tomllib
from collections.abc import Callable
from pathlib import Path

import pytest

import robodance.cli.hardware as hardware
from tests.conftest import assert_one_line_error
from tests.firmware.rdsim import FIRMWARE, Rdsim
from tests.sdk_slack import add_timeout_slack

sdk = pytest.importorskip("dynamixel_sdk")

pytestmark = pytest.mark.xdist_group("serial")

ARM = FIRMWARE / "examples" / "hobby_arm.toml"
LEFT, RIGHT, UP, DOWN, ENTER = "\x1b[D", "\x1b[C", "\x1b[A", "\x1b[B", "\r"


def _arm_copy(tmp_path: Path) -> Path:
    dst = tmp_path / "arm.toml"
    shutil.copy(ARM, dst)
    return dst


def _keys(monkeypatch: pytest.MonkeyPatch, keys: list[str]) -> list[str]:
    left = list(keys)

    def read_key() -> str:
        return left.pop(0) if left else ""  # "" = the key source ended (reads as q)

    monkeypatch.setattr(hardware, "_read_key", read_key)
    return left


def test_hand_calibration_refuses_servos_without_feedback(
    sim: Rdsim, cli: Callable[..., tuple[int, str, str]], tmp_path: Path
) -> None:
    arm = _arm_copy(tmp_path)
    before = arm.read_text()
    code, _out, err = cli("calibrate", "--from-current-pose", "--port", sim.port, "--robot", arm)
    assert code == 2
    assert_one_line_error(err, "report no", "--jog")
    code, _out, err = cli("calibrate", "--port", sim.port, "--robot", arm)
    assert code == 2
    assert_one_line_error(err, "--jog")
    assert arm.read_text() == before  # nothing written


def test_jog_calibration_stores_the_map_and_the_safe_range(
    sim: Rdsim, cli: Callable[..., tuple[int, str, str]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The servo's true zero is at 1,600 µs, 45° further at 2,100 µs (1000 µs per 90°, turning
    the board's way), and it binds below 700 µs and above 2,400 µs."""
    arm = _arm_copy(tmp_path)
    keys = [RIGHT] * 5 + [ENTER]  # 1500 -> 1600 µs in 20 µs steps: the zero
    keys += [UP] + [RIGHT] * 5 + [ENTER]  # 100 µs steps: 2100 µs, 45°
    keys += [LEFT] * 14 + [ENTER]  # 700 µs: the low end
    keys += [RIGHT] * 17 + [DOWN, LEFT, RIGHT, ENTER]  # 2400 µs (a 20 µs step out and back): high end
    left = _keys(monkeypatch, keys)
    out_cfg = tmp_path / "cal.toml"
    code, out, err = cli(
        "calibrate", "--jog", "--joint", "base_yaw", "--port", sim.port, "--robot", arm, "-o", out_cfg
    )
    assert code == 0, err
    assert left == []  # every key was used
    assert "calibrated 1 joint(s)" in out
    slope = 500.0 / 512.0  # µs per tick: 45° = 512 ticks
    want_p0, want_p1 = 1600 - slope * 2048, 1600 + slope * 2047
    # on the board, in its EEPROM area (torque off at the end)
    port = add_timeout_slack(sdk.PortHandler(sim.port))
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)

    def r(addr: int, size: int) -> int:
        fn = {2: ph.read2ByteTxRx, 4: ph.read4ByteTxRx, 1: ph.read1ByteTxRx}[size]
        v, res, _e = fn(port, 1, addr)
        assert res == sdk.COMM_SUCCESS
        return int(v) - (1 << (8 * size)) if v >= 1 << (8 * size - 1) else int(v)

    p0, p1, lo, hi = r(14, 2), r(16, 2), r(52, 4), r(48, 4)
    assert abs(p0 - want_p0) <= 2 and abs(p1 - want_p1) <= 2
    assert abs(lo - (2048 + (700 - 1600) / slope)) <= 2
    assert abs(hi - (2048 + (2400 - 1600) / slope)) <= 2
    assert r(20, 4) == 0 and r(64, 1) == 0  # Homing Offset 0, torque off
    port.closePort()
    # in the config: zero at 2048, direction 1, limits narrowed to the safe range, never widened
    doc = tomllib.loads(out_cfg.read_text())
    [j] = [j for j in doc["joints"] if j["name"] == "base_yaw"]
    assert (j["zero_offset"], j["direction"]) == (2048, 1)
    rad = 2 * math.pi / 4096
    assert j["min"] == pytest.approx(max(-1.4, (lo - 2048) * rad), abs=2e-4)
    assert j["max"] == pytest.approx(min(1.4, (hi - 2048) * rad), abs=2e-4)
    assert j["min"] >= -1.4 and j["max"] <= 1.4
    # the other joints are as they were
    other = {k["name"]: k for k in tomllib.loads(arm.read_text())["joints"]}
    for k in doc["joints"]:
        if k["name"] != "base_yaw":
            assert k == other[k["name"]]


def test_jog_calibration_stops_cleanly(
    sim: Rdsim, cli: Callable[..., tuple[int, str, str]], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """q stops with nothing written; a key source that runs dry stops too (never a loop)."""
    arm = _arm_copy(tmp_path)
    before = arm.read_text()
    _keys(monkeypatch, [RIGHT, RIGHT, "q"])
    code, _out, err = cli("calibrate", "--jog", "--joint", "base_yaw", "--port", sim.port, "--robot", arm)
    assert code == 2
    assert_one_line_error(err, "stopped", "nothing written")
    assert arm.read_text() == before
    _keys(monkeypatch, [RIGHT, ENTER, RIGHT])  # the zero, then nothing more
    code, _out, err = cli("calibrate", "--jog", "--joint", "base_yaw", "--port", sim.port, "--robot", arm)
    assert code == 2
    assert arm.read_text() == before
    # the board's calibration is back as it was (factory)
    port = add_timeout_slack(sdk.PortHandler(sim.port))
    assert port.openPort() and port.setBaudRate(1_000_000)
    ph = sdk.PacketHandler(2.0)
    v, res, _e = ph.read2ByteTxRx(port, 1, 16)
    assert res == sdk.COMM_SUCCESS and v == 3499
    port.closePort()
