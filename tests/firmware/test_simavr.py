"""The real RD-PWM12 AVR firmware in simavr, driven over its pseudo-terminal UART by the official
dynamixel_sdk, by raw packets and by the robodance CLI: identity, pulses on the pins, errors, bad
input, the Bus Watchdog, EEPROM persistence, a brown-out, and a 12-channel control loop."""

from __future__ import annotations

import os
import struct
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from robodance.backends.dynamixel.protocol import Inst, PacketParser, instruction_packet, parse_fast_sync_read
from robodance.robot.choreo import Choreography, save_choreography
from robodance.robot.config import load_robot
from tests.firmware.rdsim import CHANNELS, FIRMWARE, FIRMWARE_VERSION, MODEL_NUMBER, Rdsim, pulse_us
from tests.sdk_slack import add_timeout_slack

sdk = pytest.importorskip("dynamixel_sdk")
serial = pytest.importorskip("serial")

pytestmark = pytest.mark.xdist_group("serial")

IDS = list(range(1, CHANNELS + 1))
ARM = FIRMWARE / "examples" / "hobby_arm.toml"
ERR_INSTRUCTION, ERR_CRC, ERR_RANGE, ERR_LENGTH, ERR_LIMIT, ERR_ACCESS = 2, 3, 4, 5, 6, 7


class Sdk:
    """dynamixel_sdk on the simulator's port."""

    def __init__(self, sim: Rdsim) -> None:
        # simavr runs in simulated time and can fall behind the SDK's wall-clock timeouts under load
        self.port = add_timeout_slack(sdk.PortHandler(sim.port))
        assert self.port.openPort() and self.port.setBaudRate(1_000_000)
        self.ph = sdk.PacketHandler(2.0)

    def w1(self, dxl_id: int, addr: int, value: int) -> int:
        """Write one byte; returns the status packet's error number (0 = accepted)."""
        res, err = self.ph.write1ByteTxRx(self.port, dxl_id, addr, value)
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(err) & 0x7F

    def w2(self, dxl_id: int, addr: int, value: int) -> int:
        res, err = self.ph.write2ByteTxRx(self.port, dxl_id, addr, value & 0xFFFF)
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(err) & 0x7F

    def w4(self, dxl_id: int, addr: int, value: int) -> int:
        res, err = self.ph.write4ByteTxRx(self.port, dxl_id, addr, value & 0xFFFFFFFF)
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(err) & 0x7F

    def r1(self, dxl_id: int, addr: int) -> int:
        v, res, _err = self.ph.read1ByteTxRx(self.port, dxl_id, addr)
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(v)

    def r2s(self, dxl_id: int, addr: int) -> int:
        v, res, _err = self.ph.read2ByteTxRx(self.port, dxl_id, addr)
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(v) - 0x10000 if v >= 0x8000 else int(v)

    def r4(self, dxl_id: int, addr: int) -> int:
        v, res, _err = self.ph.read4ByteTxRx(self.port, dxl_id, addr)
        assert res == sdk.COMM_SUCCESS, self.ph.getTxRxResult(res)
        return int(v) - (1 << 32) if v >= 1 << 31 else int(v)

    def close(self) -> None:
        self.port.closePort()


class Raw:
    """Raw bytes on the simulator's port: any packet, good or bad, and the status packets back."""

    def __init__(self, sim: Rdsim) -> None:
        self.ser = serial.Serial(sim.port, 1_000_000, timeout=0)

    def exchange(self, data: bytes, wait: float = 0.05) -> list[tuple[int, int, bytes, bool]]:
        """Send bytes, collect status packets for ``wait`` s: ``[(id, err, data, crc_ok), ...]``."""
        self.ser.reset_input_buffer()
        self.ser.write(data)
        parser = PacketParser()
        got = []
        end = time.monotonic() + wait
        while time.monotonic() < end:
            for p in parser.feed(self.ser.read(4096)):
                got.append((p.id, p.params[0], bytes(p.params[1:]), p.crc_ok))
            time.sleep(0.002)
        return got

    def ask(
        self, dxl_id: int, inst: int, params: bytes = b"", wait: float = 0.05
    ) -> list[tuple[int, int, bytes, bool]]:
        return self.exchange(instruction_packet(dxl_id, inst, params), wait)

    def close(self) -> None:
        self.ser.close()


def _sync_write(s: Sdk, addr: int, size: int, values: dict[int, int]) -> None:
    g = sdk.GroupSyncWrite(s.port, s.ph, addr, size)
    for i, v in values.items():
        assert g.addParam(i, list((v & ((1 << (8 * size)) - 1)).to_bytes(size, "little")))
    assert g.txPacket() == sdk.COMM_SUCCESS


def test_identity_ping_and_broadcast_ping(sim: Rdsim) -> None:
    s = Sdk(sim)
    model, res, err = s.ph.ping(s.port, 1)
    assert res == sdk.COMM_SUCCESS and err == 0 and model == MODEL_NUMBER
    found, res = s.ph.broadcastPing(s.port)
    assert res == sdk.COMM_SUCCESS
    assert sorted(found) == IDS
    assert all(v == [MODEL_NUMBER, FIRMWARE_VERSION] for v in found.values())
    assert s.r1(12, 6) == FIRMWARE_VERSION and s.r1(12, 7) == 12
    _model, res, _err = s.ph.ping(s.port, 13)  # nobody
    assert res == sdk.COMM_RX_TIMEOUT
    s.close()


def test_the_simulator_asks_for_the_cpu_it_needs_where_allowed(sim: Rdsim) -> None:
    """Behind wall time the simulated board would look dead to the host (its replies later and later):
    where the system allows it (root) the simulator runs at nice -10; elsewhere at its parent's priority."""
    mine = os.getpriority(os.PRIO_PROCESS, 0)
    assert os.getpriority(os.PRIO_PROCESS, sim.proc.pid) == (-10 if os.geteuid() == 0 else mine)


def test_sync_write_drives_the_pins_and_sync_read_follows(sim: Rdsim) -> None:
    s = Sdk(sim)
    assert sim.pulses() == [0.0] * CHANNELS  # torque off: no pulses
    goals = {i: 1100 + 160 * i for i in IDS}  # 1260 .. 3020 ticks
    _sync_write(s, 64, 1, dict.fromkeys(IDS, 1))
    _sync_write(s, 116, 4, goals)
    # the first move after power-up is slow (5 rev/min: up to 3 s for these), then Moving ends
    # (the board starts a move at its next 20 ms frame: on a fast host Moving still reads 0 just after
    # the write, so first wait for the move to begin, then for it to end)
    end = time.monotonic() + 1
    while not any(s.r1(i, 122) for i in IDS) and time.monotonic() < end:
        pass
    end = time.monotonic() + 30
    while any(s.r1(i, 122) for i in IDS) and time.monotonic() < end:
        pass
    # Moving (122) ends while the last ticks still creep in under the Moving Threshold: the pulses
    # are steady (and their jitter is the timer's alone) once Present Position is the goal.
    while any(s.r4(i, 132) != goals[i] for i in IDS) and time.monotonic() < end:
        pass
    sim.reset_stats()
    time.sleep(0.2)
    widths = sim.pulses()
    for i in IDS:
        assert widths[i - 1] == pytest.approx(pulse_us(goals[i]), abs=1.0), i
    for lo, hi in sim.jitter():
        assert hi - lo <= 1.0  # 0.5 us timer steps: no jitter beyond one step while the bus is idle
    sr = sdk.GroupSyncRead(s.port, s.ph, 132, 4)
    for i in IDS:
        sr.addParam(i)
    assert sr.txRxPacket() == sdk.COMM_SUCCESS
    for i in IDS:
        assert sr.getData(i, 132, 4) == goals[i]
    assert all(s.r1(i, 122) == 0 for i in (1, 12))  # Moving
    # Fast Sync Read of the whole status block the backend uses (126..146): one packet.
    s.close()
    raw = Raw(sim)
    raw.ser.write(instruction_packet(0xFE, Inst.FAST_SYNC_READ, struct.pack("<HH", 126, 21) + bytes(IDS)))
    time.sleep(0.05)
    [pkt] = PacketParser(unstuff_status=False).feed(raw.ser.read(4096))
    assert pkt.crc_ok and pkt.id == 0xFE
    parts = parse_fast_sync_read(pkt.raw[8:], 21)  # from the first ERR to the end, CRC included
    assert [(err, i) for err, i, _ in parts] == [(0, i) for i in IDS]
    for _err, i, data in parts:
        assert int.from_bytes(data[6:10], "little") == goals[i]  # Present Position (132)
        assert int.from_bytes(data[18:20], "little") == pytest.approx(50, abs=2)  # 5.0 V logic supply
    raw.close()
    s = Sdk(sim)
    # Calibration: Pulse At Tick 0 / 4095 (14/16) are EEPROM: torque off first.
    assert s.w2(3, 14, 1000) == ERR_ACCESS
    assert s.w1(3, 64, 0) == 0
    # A channel's own EEPROM fields unlock with its torque; the board's (Baud Rate) stay locked
    # while any channel has torque on.
    assert s.w1(3, 8, 3) == ERR_ACCESS
    assert s.w2(3, 14, 1000) == 0 and s.w2(3, 16, 2000) == 0
    assert s.r2s(3, 14) == 1000 and s.r2s(3, 16) == 2000
    assert s.w1(3, 64, 1) == 0  # (after its first move the channel restarts at once)
    time.sleep(0.1)
    assert sim.pulses()[2] == pytest.approx(pulse_us(goals[3], 1000, 2000), abs=1.0)
    s.close()


def test_errors_answer_with_the_documented_numbers(sim: Rdsim) -> None:
    s, raw = Sdk(sim), Raw(sim)
    assert s.w1(1, 64, 2) == ERR_RANGE  # Torque Enable 0/1
    assert s.w1(1, 11, 1) == ERR_RANGE  # only position mode
    assert s.w4(1, 48, 3000) == 0  # Max Position Limit
    assert s.w4(1, 116, 3500) == ERR_LIMIT
    assert s.w4(1, 0, 1) == ERR_ACCESS  # Model Number is read-only
    assert s.w1(1, 64, 1) == 0
    assert s.w1(1, 9, 10) == ERR_ACCESS  # EEPROM while torque is on
    [(i, err, _d, ok)] = raw.ask(1, 0x07)  # undefined instruction
    assert (i, err, ok) == (1, ERR_INSTRUCTION, True)
    [(_i, err, data, _ok)] = raw.ask(1, Inst.READ, struct.pack("<HH", 236, 10))  # past the table end
    assert err == ERR_ACCESS
    assert data == bytes(10)  # as an XL430: the bytes asked for come with the error (zeros)
    # ... so the SDK's readers never index an empty reply
    v, res, e = s.ph.read4ByteTxRx(s.port, 1, 238)
    assert (v, res, e & 0x7F) == (0, sdk.COMM_SUCCESS, ERR_ACCESS)
    v, res, e = s.ph.read1ByteTxRx(s.port, 1, 240)
    assert (v, res, e & 0x7F) == (0, sdk.COMM_SUCCESS, ERR_ACCESS)
    [(_i, err, _d, _ok)] = raw.ask(1, Inst.WRITE, b"\x74\x00")  # no data
    assert err == ERR_LENGTH
    [(_i, err, _d, _ok)] = raw.ask(1, Inst.WRITE, b"\x74\x00\x00\x08")  # half of Goal Position
    assert err == ERR_LENGTH
    bad = bytearray(instruction_packet(1, Inst.PING))
    bad[-1] ^= 0x55
    assert raw.exchange(bytes(bad)) == []  # a bad CRC is not answered
    assert raw.ask(0xFE, Inst.READ, struct.pack("<HH", 132, 4)) == []  # broadcast READ: silence
    raw.close()
    s.close()


def test_bad_input_never_wedges_the_bus(sim: Rdsim) -> None:
    raw = Raw(sim)
    ping = instruction_packet(2, Inst.PING)
    # A host that stops in the middle of a packet: the byte timeout drops it.
    assert raw.exchange(instruction_packet(2, Inst.WRITE, b"\x41\x00\x01")[:9], wait=0.02) == []
    [(i, err, data, ok)] = raw.exchange(ping)
    assert (i, err, ok) == (2, 0, True) and data == struct.pack("<HB", MODEL_NUMBER, FIRMWARE_VERSION)
    # A LEN far beyond any buffer, then noise (no FF FF FD in it), then a ping.
    rng = np.random.default_rng(6)
    noise = bytes(b for b in rng.integers(0, 256, 3000, dtype=np.uint8).tobytes() if b != 0xFF)
    assert raw.exchange(b"\xff\xff\xfd\x00\x02\xff\xf0\x02" + noise, wait=0.1) == []
    [(i, _err, _data, ok)] = raw.exchange(ping)
    assert i == 2 and ok
    # Back-to-back pings, 50 of them in one write: the last one is answered.
    got = raw.exchange(ping * 50, wait=0.1)
    assert got and got[-1][0] == 2 and all(ok for *_, ok in got)
    [(i, _err, _data, ok)] = raw.exchange(ping)
    assert i == 2 and ok
    raw.close()


def test_bus_watchdog_releases_the_servos(sim: Rdsim) -> None:
    s = Sdk(sim)
    assert s.w1(5, 98, 5) == 0  # 100 ms
    assert s.w1(5, 64, 1) == 0
    assert s.w4(5, 116, 2500) == 0
    time.sleep(0.05)
    assert sim.pulses()[4] > 0
    time.sleep(0.3)  # the host goes silent
    assert sim.pulses()[4] == 0.0
    assert s.r1(5, 98) == 0xFF  # tripped
    assert s.w4(5, 116, 2400) == ERR_RANGE  # refused until the watchdog is cleared
    assert s.w1(5, 98, 0) == 0
    assert s.w4(5, 116, 2400) == 0
    time.sleep(0.1)
    assert sim.pulses()[4] == pytest.approx(pulse_us(2400), abs=1.0)
    s.close()


def test_eeprom_survives_a_power_cycle(make_sim: Callable[..., Rdsim], tmp_path: Path) -> None:
    image = tmp_path / "eeprom.bin"
    sim = make_sim(eeprom=image)
    s = Sdk(sim)
    # ID 12 -> 42: the status comes from the new ID (as the virtual bus does), so no TxRx here.
    assert s.ph.write1ByteTxOnly(s.port, 12, 7, 42) == sdk.COMM_SUCCESS
    time.sleep(0.01)  # let that status go by before talking again (half duplex)
    assert s.w2(4, 14, -300) == 0 and s.w2(4, 16, 3300) == 0
    assert s.w4(4, 52, 100) == 0
    time.sleep(0.3)  # written in the background, a byte at a time
    s.close()
    sim.reset()
    s = Sdk(sim)
    _model, res, _err = s.ph.ping(s.port, 42)
    assert res == sdk.COMM_SUCCESS
    _model, res, _err = s.ph.ping(s.port, 12)
    assert res == sdk.COMM_RX_TIMEOUT
    assert (s.r2s(4, 14), s.r2s(4, 16), s.r4(4, 52)) == (-300, 3300, 100)
    s.close()
    sim.stop()
    # And across simulator runs, through the image file.
    sim = make_sim(eeprom=image)
    s = Sdk(sim)
    assert s.r2s(4, 14) == -300
    _model, res, _err = s.ph.ping(s.port, 42)
    assert res == sdk.COMM_SUCCESS
    s.close()


def test_brown_out_latches_a_voltage_error(sim: Rdsim) -> None:
    s = Sdk(sim)
    assert s.w1(1, 64, 1) == 0 and s.w4(1, 116, 2048) == 0
    sim.set_vcc(3300)  # below Min Voltage Limit (4.0 V)
    time.sleep(0.2)
    assert s.r1(1, 70) & 0x01  # Hardware Error Status: input voltage
    _model, res, err = s.ph.ping(s.port, 1)
    assert res == sdk.COMM_SUCCESS and err & 0x80  # Alert
    assert s.r1(1, 64) == 0  # Shutdown turned the torque off
    assert sim.pulses()[0] == 0.0
    sim.set_vcc(5000)
    time.sleep(0.2)
    assert s.r1(1, 70) & 0x01  # latched until REBOOT
    res, _err = s.ph.reboot(s.port, 1)
    assert res == sdk.COMM_SUCCESS
    time.sleep(0.05)
    assert s.r1(1, 70) == 0 and s.w1(1, 64, 1) == 0
    s.close()


def test_twelve_channel_control_loop_loses_nothing(sim: Rdsim) -> None:
    """Sync Write of 12 goals + Sync Read of 12 positions, 300 times back to back (the rate is
    measured by bench/bench_firmware.py, not asserted here)."""
    s = Sdk(sim)
    _sync_write(s, 64, 1, dict.fromkeys(IDS, 1))
    sw = sdk.GroupSyncWrite(s.port, s.ph, 116, 4)
    sr = sdk.GroupSyncRead(s.port, s.ph, 132, 4)
    for i in IDS:
        sr.addParam(i)
    sim.reset_stats()
    failures = 0
    for k in range(300):
        sw.clearParam()
        for i in IDS:
            sw.addParam(i, list((1024 + (k * 10 + i * 100) % 2048).to_bytes(4, "little")))
        assert sw.txPacket() == sdk.COMM_SUCCESS
        failures += sr.txRxPacket() != sdk.COMM_SUCCESS
    st = sim.stats()
    assert failures == 0
    assert st["replies"] >= 300 and st["dropped"] == 0
    s.close()


def test_robodance_scan_finds_the_board(sim: Rdsim, cli: Callable[..., tuple[int, str, str]]) -> None:
    code, out, err = cli("scan", "--port", sim.port)
    assert code == 0, err
    rows = [ln.split() for ln in out.splitlines() if ln.split() and ln.split()[0].isdigit()]
    assert [int(r[0]) for r in rows] == IDS
    assert all(r[1:5] == ["RD-PWM12", str(MODEL_NUMBER), str(FIRMWARE_VERSION), "1000000"] for r in rows)
    assert "found 12 servo(s)" in out


def test_baud_rate_change_moves_the_whole_board(sim: Rdsim) -> None:
    s = Sdk(sim)
    assert s.w1(1, 8, 1) == 0  # 57600: answered at the old baud, then the UART switches
    time.sleep(0.05)
    _model, res, _err = s.ph.ping(s.port, 7)
    assert res == sdk.COMM_RX_TIMEOUT  # the host still at 1 Mbps hears nothing
    assert s.port.setBaudRate(57600)
    model, res, _err = s.ph.ping(s.port, 7)  # every channel moved: one UART
    assert res == sdk.COMM_SUCCESS and model == MODEL_NUMBER
    assert s.r1(12, 8) == 1
    s.close()


def _arm_dance(seconds: float = 1.0, fps: float = 50.0) -> Choreography:
    robot = load_robot(ARM)
    t = np.arange(int(seconds * fps) + 1) / fps
    a = np.minimum(0.3, 0.8 * (robot.upper - robot.home))
    q = robot.home + a * (0.5 - 0.5 * np.cos(2 * np.pi * t / 1.0))[:, None]
    return Choreography(robot.name, robot.joint_names, q, fps, source={"test": "firmware"})


def test_robodance_play_on_the_board(sim: Rdsim, cli: Callable[..., tuple[int, str, str]]) -> None:
    save_choreography("arm.chor.json", _arm_dance())
    code, out, err = cli("play", "arm.chor.json", "--robot", ARM, "--port", sim.port, "--telemetry", "t.npz")
    assert code == 0, err
    assert "(completed)" in out
    with np.load("t.npz") as z:
        commanded, measured, phase = z["commanded"], z["measured"], z["phase"]
    assert commanded.shape == measured.shape and len(commanded) >= 40
    dance = phase == 1
    # Present Position is the slew-model estimate: in the dance it follows the commands closely.
    assert dance.sum() >= 40 and np.abs(commanded[dance] - measured[dance]).max() < 0.2
    # Before it, the board's own slow first move (the start pose was unknown): the first pose is
    # sent as is and the estimate closes in on it (its speed: test_safety_e2e.py).
    ramp = np.flatnonzero(phase == 0)
    assert len(ramp) >= 1 and np.all(commanded[ramp] == commanded[ramp[0]])
    gap = np.abs(measured[ramp] - commanded[ramp[0]]).max(axis=1)
    assert np.all(np.diff(gap) <= 1e-9) and gap[-1] < 0.02
    # stop_policy "relax": the pulses stop when the dance ends.
    time.sleep(0.1)
    assert sim.pulses()[:6] == [0.0] * 6
