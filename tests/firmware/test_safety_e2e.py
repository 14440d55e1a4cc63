"""The real firmware in simavr: a safe power-up (no pulses until a goal comes with torque on, a
slow first move from where the pulses last stopped), the clamp of every pulse to Min/Max
Position Limit with Present Position reporting the pulse sent, and a board that resets when its
port opens (an Uno's DTR auto-reset) with robodance losing no command."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import pytest

from robodance.backends.dynamixel.bus import DxlBus
from robodance.backends.dynamixel.tables import Reg, load_model
from tests.firmware.rdsim import CHANNELS, MODEL_NUMBER, Rdsim, pulse_us
from tests.sdk_slack import add_timeout_slack

sdk = pytest.importorskip("dynamixel_sdk")

pytestmark = pytest.mark.xdist_group("serial")

IDS = list(range(1, CHANNELS + 1))
START_VELOCITY = 22  # DXL_START_VELOCITY, 0.229 rev/min units


class Sdk:
    def __init__(self, sim: Rdsim) -> None:
        self.port = add_timeout_slack(sdk.PortHandler(sim.port))
        assert self.port.openPort() and self.port.setBaudRate(1_000_000)
        self.ph = sdk.PacketHandler(2.0)

    def w(self, dxl_id: int, addr: int, value: int, size: int) -> int:
        fn = {1: self.ph.write1ByteTxRx, 2: self.ph.write2ByteTxRx, 4: self.ph.write4ByteTxRx}[size]
        res, err = fn(self.port, dxl_id, addr, value & ((1 << (8 * size)) - 1))
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(err) & 0x7F

    def r(self, dxl_id: int, addr: int, size: int) -> int:
        fn = {1: self.ph.read1ByteTxRx, 2: self.ph.read2ByteTxRx, 4: self.ph.read4ByteTxRx}[size]
        v, res, _err = fn(self.port, dxl_id, addr)
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(v) - (1 << (8 * size)) if v >= 1 << (8 * size - 1) else int(v)

    def wait_still(self, dxl_id: int, within_s: float = 30.0) -> None:
        """Until Moving (122) is 0 (a deadline for a stuck test, not a speed check)."""
        time.sleep(0.05)  # Moving follows a new goal at the next 20 ms frame
        end = time.monotonic() + within_s
        while time.monotonic() < end:
            if self.r(dxl_id, 122, 1) == 0:
                return
        raise AssertionError(f"servo {dxl_id} still moving after {within_s} s")

    def close(self) -> None:
        self.port.closePort()


def test_power_up_sends_no_pulse_until_a_goal_comes_with_torque(
    make_sim: Callable[..., Rdsim], tmp_path: Path
) -> None:
    sim = make_sim(eeprom=tmp_path / "ee.bin")
    s = Sdk(sim)
    assert s.w(1, 116, 3000, 4) == 0  # a goal before torque (robodance writes one): not yet
    assert s.w(1, 64, 1, 1) == 0
    time.sleep(0.1)
    assert sim.pulses()[0] == 0.0  # torque on, but where the horn is is unknown: the servo stays limp
    assert s.r(1, 132, 4) == 2048  # the guess (a new board: the middle of its limits)
    assert s.w(1, 116, 3000, 4) == 0  # the first goal with torque on
    time.sleep(0.1)
    assert sim.pulses()[0] > 0.0
    # The first move is slow whatever the profile says (Profile Velocity 0: unlimited).
    speeds = []
    for _ in range(30):
        speeds.append(abs(s.r(1, 128, 4)))  # Present Velocity, 0.229 rev/min
    assert 0 < max(speeds) <= START_VELOCITY + 1  # (rounding of the unit)
    assert s.r(1, 122, 1) == 1  # still on its way
    s.wait_still(1)
    assert s.r(1, 132, 4) == 3000
    # After the first move the profile is the host's again: a fast move.
    assert s.w(1, 116, 2000, 4) == 0
    # Sampled over the move's first second of wall time (simavr runs in real time; the board updates a
    # channel every 20 ms frame, so a fast host can read ten times before the move has begun).
    seen, until = 0, time.monotonic() + 1.0
    while time.monotonic() < until and seen <= 4 * START_VELOCITY:
        seen = max(seen, abs(s.r(1, 128, 4)))
    assert seen > 4 * START_VELOCITY
    s.wait_still(1)
    # Where the pulses stop is kept: the next power-up starts from there, not from the centre.
    assert s.w(1, 64, 0, 1) == 0
    time.sleep(1.0)  # the EEPROM save, in the background (a byte per pass of the main loop)
    s.close()
    sim.reset()
    s = Sdk(sim)
    assert abs(s.r(1, 132, 4) - 2000) <= 8  # within half of the 16-tick step it is kept in
    assert s.r(2, 132, 4) == 2048  # a channel that never moved: the middle
    assert s.w(1, 64, 1, 1) == 0
    time.sleep(0.1)
    assert sim.pulses()[0] == 0.0
    s.close()


def test_every_pulse_stays_inside_the_position_limits(sim: Rdsim) -> None:
    s = Sdk(sim)
    assert s.w(2, 52, 1500, 4) == 0 and s.w(2, 48, 2600, 4) == 0  # Min / Max Position Limit
    assert s.w(3, 52, 0, 4) == 0
    for dxl_id in (2, 3):
        assert s.w(dxl_id, 64, 1, 1) == 0
        assert s.w(dxl_id, 116, 2048, 4) == 0  # the first (slow, short) move
        s.wait_still(dxl_id)
    # A goal past the pulse's reach (4000 ticks: 3,405 us by the map, clamped to 2,500 us) reads
    # back as where the pulse stopped (tick 3072), not as the goal; Moving ends.
    assert s.w(3, 116, 4000, 4) == 0
    s.wait_still(3)
    assert s.r(3, 132, 4) == 3072 and s.r(3, 140, 4) == 3072
    time.sleep(0.1)
    assert sim.pulses()[2] == pytest.approx(2500.0, abs=0.6)
    # Goals every frame, faster than the profile follows (trapezoid, then a reversal at the
    # limit): the pulse never leaves [pulse(1500), pulse(2600)].
    assert s.w(2, 108, 50, 4) == 0 and s.w(2, 112, 300, 4) == 0
    sim.reset_stats()
    for k in range(60):
        assert s.w(2, 116, 2600 if (k // 6) % 2 else 1500, 4) == 0
    time.sleep(0.2)
    lo, hi = sim.jitter()[1]
    assert lo >= pulse_us(1500) - 0.6 and hi <= pulse_us(2600) + 0.6
    s.close()


def _first_ping_raw(port_name: str) -> int:
    """The SDK's PING right after opening (no wait): the result code."""
    port = sdk.PortHandler(port_name)
    assert port.openPort() and port.setBaudRate(1_000_000)
    _model, res, _err = sdk.PacketHandler(2.0).ping(port, 1)
    port.closePort()
    return int(res)


def test_a_board_that_resets_on_open_loses_no_command(
    make_sim: Callable[..., Rdsim], cli: Callable[..., tuple[int, str, str]]
) -> None:
    sim = make_sim(reset_on_open_ms=800)
    # What a program that does not wait sees: its first packets reach the bootloader.
    assert _first_ping_raw(sim.port) != sdk.COMM_SUCCESS
    # robodance waits for the first answer after opening the port (up to 2 s).
    with DxlBus(sim.port, 1_000_000) as bus:
        assert bus.ping(1) == (MODEL_NUMBER, 1)
        spec = load_model("RD-PWM12")
        assert bus.read(5, spec[Reg.ID]) == 5
    assert (
        int(sim.cmd("opens").split()[1]) >= 2
    )  # every open reset the board (the SDK reopens on setBaudRate)
    code, out, err = cli("scan", "--port", sim.port)
    assert code == 0, err
    assert "found 12 servo(s)" in out
