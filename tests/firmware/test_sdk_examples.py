"""The official DynamixelSDK Protocol 2.0 example programs (python/tests/protocol2_0 of
ROBOTIS-GIT/DynamixelSDK) against the simulated default RD-PWM12 build.

Each driver below makes the calls its example makes, in the same order, with the same control
flow (written afresh here, not copied); a key press is taken from a scripted list instead of the
terminal. What differs from the examples is what they say to change for a product: the port, the
baud rate (the board's factory 1 Mbps; the examples' 57600), the IDs, and the position range the
examples ask to take from the product's e-Manual ("Refer to the Minimum Position Limit"): a hobby
servo's pulses reach ±90° (ticks 1024..3072 with the factory calibration; firmware/README.md §3),
and an example that waits for a goal its servo can never reach would wait for ever. Where the board
documents a refusal (Operating Mode 4, extended position, in clear_multi_turn) it answers the way a
real servo answers a value it lacks: Data Range Error, and the example goes on.

Every driver returns what its example prints, as data, and the test checks it. Like the examples,
the drivers go on polling after a failed read (under a loaded CI host an SDK timeout can expire
before the simulator's reply arrives); what the board itself did stays strict: after each test its
harness must report no byte dropped or stuck (`_clean`)."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

import pytest

from tests.firmware.rdsim import MODEL_NUMBER, Rdsim
from tests.sdk_slack import add_timeout_slack

sdk = pytest.importorskip("dynamixel_sdk")

pytestmark = pytest.mark.xdist_group("serial")

BAUDRATE = 1_000_000
ESC, SPACE = chr(0x1B), chr(0x20)
# X-series addresses, as the examples give them
ADDR_TORQUE_ENABLE, ADDR_LED_RED, ADDR_GOAL_POSITION, ADDR_PRESENT_POSITION = 64, 65, 116, 132
ADDR_OPERATING_MODE, ADDR_MOVING, ADDR_BAUDRATE = 11, 122, 8
LEN_GOAL_POSITION = LEN_PRESENT_POSITION = 4
LEN_LED_RED = LEN_MOVING = 1
# the product's range (see the module docstring)
DXL_MINIMUM_POSITION_VALUE, DXL_MAXIMUM_POSITION_VALUE = 1024, 3072
DXL_MOVING_STATUS_THRESHOLD = 20
# Every wait loop of the examples is unbounded; here a stuck one fails the test instead. The bound is
# wall time, not a count of polls: simavr runs the board in real time, so the board's slow first move
# (5 rev/min, 180 degrees in about 6 s) needs the same seconds however fast the host polls.
POLL_SECONDS = 30.0


def _polls() -> Iterator[int]:
    deadline, k = time.monotonic() + POLL_SECONDS, 0
    while time.monotonic() < deadline:
        yield k
        k += 1


class Keys:
    """The terminal of an example: ``getch`` hands out scripted keys, ``kbhit`` says whether the
    next key is due (after ``after`` polls of the loop that asks)."""

    def __init__(self, keys: list[str], hit_after: int = 0) -> None:
        self._keys: Iterator[str] = iter(keys)
        self._hit_after = hit_after
        self._polls = 0

    def getch(self) -> str:
        return next(self._keys)

    def kbhit(self) -> bool:
        self._polls += 1
        return self._polls > self._hit_after


def _there(goal: int, *present: int) -> bool:
    """Every servo within the examples' moving threshold of the goal (their loop's exit test)."""
    return all(abs(goal - p) <= DXL_MOVING_STATUS_THRESHOLD for p in present)


Row = TypeVar("Row", bound=tuple[int, ...])


def _back_and_forth(keys: Keys, send: Callable[[int], None], read: Callable[[int], Row | None]) -> list[Row]:
    """The examples' main loop: per key until ESC, ``send`` the next goal (min, max, min, ...), then
    ``read`` until it returns a row (the servos arrived; None: not yet, or a failed read that the
    example prints and repeats). The rows, one per move."""
    out: list[Row] = []
    goals, index = [DXL_MINIMUM_POSITION_VALUE, DXL_MAXIMUM_POSITION_VALUE], 0
    while keys.getch() != ESC:
        send(goals[index])
        for _ in _polls():
            row = read(goals[index])
            if row is not None:
                break
        else:
            raise AssertionError(f"the servos never reached {goals[index]}")
        out.append(row)
        index = 1 - index
    return out


def _port(sim: Rdsim) -> Any:
    port = add_timeout_slack(sdk.PortHandler(sim.port))
    assert port.openPort()
    assert port.setBaudRate(BAUDRATE)
    return port


def _dword(v: int) -> list[int]:
    return [
        sdk.DXL_LOBYTE(sdk.DXL_LOWORD(v)),
        sdk.DXL_HIBYTE(sdk.DXL_LOWORD(v)),
        sdk.DXL_LOBYTE(sdk.DXL_HIWORD(v)),
        sdk.DXL_HIBYTE(sdk.DXL_HIWORD(v)),
    ]


def _signed(v: int) -> int:
    return v - (1 << 32) if v >= 1 << 31 else v


def _torque(port: Any, ph: Any, ids: Sequence[int], on: int) -> None:
    """Torque Enable := ``on`` on each servo, acknowledged (the examples' first and last step)."""
    for dxl_id in ids:
        assert ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, on) == (sdk.COMM_SUCCESS, 0)


def _finish(port: Any, ph: Any, ids: Sequence[int], group: Any) -> None:
    """How the group examples end: the read group cleared, torque off, the port closed."""
    group.clearParam()
    _torque(port, ph, ids, 0)
    port.closePort()


# --- the examples --------------------------------------------------------------------------------


def ex_ping(sim: Rdsim, dxl_id: int) -> tuple[int, int, int]:
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    model, result, error = ph.ping(port, dxl_id)
    port.closePort()
    return model, result, error


def ex_broadcast_ping(sim: Rdsim) -> tuple[dict[int, list[int]], int]:
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    found, result = ph.broadcastPing(port)
    port.closePort()
    return dict(found), result


def ex_read_write(sim: Rdsim, dxl_id: int, keys: Keys) -> list[tuple[int, int]]:
    """Torque on; per key: goal min/max, read Present Position until within the threshold."""
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    result, error = ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 1)
    assert (result, error) == (sdk.COMM_SUCCESS, 0)

    def send(goal: int) -> None:
        assert ph.write4ByteTxRx(port, dxl_id, ADDR_GOAL_POSITION, goal) == (sdk.COMM_SUCCESS, 0)

    def read(goal: int) -> tuple[int, int] | None:
        present, result, error = ph.read4ByteTxRx(port, dxl_id, ADDR_PRESENT_POSITION)
        if result != sdk.COMM_SUCCESS:  # the example prints it and reads again
            return None
        assert error == 0
        return (goal, present) if _there(goal, present) else None

    out = _back_and_forth(keys, send, read)
    assert ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 0) == (sdk.COMM_SUCCESS, 0)
    port.closePort()
    return out


def _sync_loop(sim: Rdsim, ids: tuple[int, int], keys: Keys, fast: bool) -> list[tuple[int, int, int]]:
    """sync_read_write.py (fast=False) and fast_sync_read.py (fast=True)."""
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    sw = sdk.GroupSyncWrite(port, ph, ADDR_GOAL_POSITION, LEN_GOAL_POSITION)
    sr = sdk.GroupSyncRead(port, ph, ADDR_PRESENT_POSITION, LEN_PRESENT_POSITION)
    for dxl_id in ids:
        assert ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 1) == (sdk.COMM_SUCCESS, 0)
        assert sr.addParam(dxl_id)

    def send(goal: int) -> None:
        for dxl_id in ids:
            assert sw.addParam(dxl_id, _dword(goal))
        assert sw.txPacket() == sdk.COMM_SUCCESS
        sw.clearParam()

    def read(goal: int) -> tuple[int, int, int] | None:
        if (sr.fastSyncRead() if fast else sr.txRxPacket()) != sdk.COMM_SUCCESS:
            return None  # printed by the example, which reads again
        for dxl_id in ids:
            assert sr.isAvailable(dxl_id, ADDR_PRESENT_POSITION, LEN_PRESENT_POSITION)
        p1, p2 = (sr.getData(i, ADDR_PRESENT_POSITION, LEN_PRESENT_POSITION) for i in ids)
        return (goal, p1, p2) if _there(goal, p1, p2) else None

    out = _back_and_forth(keys, send, read)
    _finish(port, ph, ids, sr)
    return out


def _bulk_loop(sim: Rdsim, ids: tuple[int, int], keys: Keys, fast: bool) -> list[tuple[int, int, int]]:
    """bulk_read_write.py (fast=False) and fast_bulk_read.py (fast=True): Present Position of the
    first servo and the LED of the second, written and read in one packet each."""
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    bw, br = sdk.GroupBulkWrite(port, ph), sdk.GroupBulkRead(port, ph)
    dxl1, dxl2 = ids
    _torque(port, ph, ids, 1)
    assert br.addParam(dxl1, ADDR_PRESENT_POSITION, LEN_PRESENT_POSITION)
    assert br.addParam(dxl2, ADDR_LED_RED, LEN_LED_RED)

    def send(goal: int) -> None:
        assert bw.addParam(dxl1, ADDR_GOAL_POSITION, LEN_GOAL_POSITION, _dword(goal))
        assert bw.addParam(dxl2, ADDR_LED_RED, LEN_LED_RED, [int(goal == DXL_MAXIMUM_POSITION_VALUE)])
        assert bw.txPacket() == sdk.COMM_SUCCESS
        bw.clearParam()

    def read(goal: int) -> tuple[int, int, int] | None:
        if (br.fastBulkRead() if fast else br.txRxPacket()) != sdk.COMM_SUCCESS:
            return None
        assert br.isAvailable(dxl1, ADDR_PRESENT_POSITION, LEN_PRESENT_POSITION)
        assert br.isAvailable(dxl2, ADDR_LED_RED, LEN_LED_RED)
        position = br.getData(dxl1, ADDR_PRESENT_POSITION, LEN_PRESENT_POSITION)
        led = br.getData(dxl2, ADDR_LED_RED, LEN_LED_RED)
        return (goal, position, led) if _there(goal, position) else None

    out = _back_and_forth(keys, send, read)
    _finish(port, ph, ids, br)
    return out


def ex_indirect_address(sim: Rdsim, dxl_id: int, keys: Keys) -> list[tuple[int, int, int, int]]:
    """Goal Position + LED written through Indirect Data 1-5 (224..228), Moving + Present Position
    read through Indirect Data 6-10 (229..233)."""
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    sw = sdk.GroupSyncWrite(port, ph, 224, LEN_GOAL_POSITION + LEN_LED_RED)
    sr = sdk.GroupSyncRead(port, ph, 229, LEN_MOVING + LEN_PRESENT_POSITION)
    assert ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 0) == (sdk.COMM_SUCCESS, 0)
    names = [ADDR_GOAL_POSITION + k for k in range(4)] + [ADDR_LED_RED]
    names += [ADDR_MOVING] + [ADDR_PRESENT_POSITION + k for k in range(4)]
    for k, addr in enumerate(names):
        assert ph.write2ByteTxRx(port, dxl_id, 168 + 2 * k, addr) == (sdk.COMM_SUCCESS, 0)
    assert sr.addParam(dxl_id)
    assert ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 1) == (sdk.COMM_SUCCESS, 0)

    def send(goal: int) -> None:
        assert sw.addParam(dxl_id, [*_dword(goal), int(goal == DXL_MAXIMUM_POSITION_VALUE)])  # LED on at max
        assert sw.txPacket() == sdk.COMM_SUCCESS
        sw.clearParam()

    def read(goal: int) -> tuple[int, int, int, int] | None:
        if sr.txRxPacket() != sdk.COMM_SUCCESS:
            return None
        assert sr.isAvailable(dxl_id, 229, LEN_MOVING)
        assert sr.isAvailable(dxl_id, 230, LEN_PRESENT_POSITION)
        moving = sr.getData(dxl_id, 229, LEN_MOVING)
        position = sr.getData(dxl_id, 230, LEN_PRESENT_POSITION)
        if moving == 1 or not _there(goal, position):
            return None
        led, result, error = ph.read1ByteTxRx(port, dxl_id, ADDR_LED_RED)
        assert (result, error) == (sdk.COMM_SUCCESS, 0)
        return (goal, position, moving, led)

    out = _back_and_forth(keys, send, read)
    _finish(port, ph, [dxl_id], sr)
    return out


def ex_clear_multi_turn(sim: Rdsim, dxl_id: int, keys: Keys) -> list[tuple[str, int, int]]:
    """Extended position mode, a goal of 256 turns, SPACE: stop where it is and CLEAR."""
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    log: list[tuple[str, int, int]] = []
    max_position_value = 1048575
    result, error = ph.write1ByteTxRx(port, dxl_id, ADDR_OPERATING_MODE, 4)
    log.append(("operating mode 4", result, error))
    result, error = ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 1)
    log.append(("torque on", result, error))
    present = 0
    while True:
        if keys.getch() == ESC:
            break
        result, error = ph.write4ByteTxRx(port, dxl_id, ADDR_GOAL_POSITION, max_position_value)
        log.append(("goal", result, error))
        for _ in _polls():
            present, result, error = ph.read4ByteTxRx(port, dxl_id, ADDR_PRESENT_POSITION)
            if result != sdk.COMM_SUCCESS:
                continue
            assert error == 0
            if keys.kbhit():
                c = keys.getch()
                if c == SPACE:
                    result, error = ph.write4ByteTxRx(port, dxl_id, ADDR_GOAL_POSITION, present)
                    log.append(("stop", result, error))
                    result, error = ph.clearMultiTurn(port, dxl_id)
                    log.append(("clear", result, error))
                    present, result, error = ph.read4ByteTxRx(port, dxl_id, ADDR_PRESENT_POSITION)
                    log.append(("present", result, present))
                    break
                if c == ESC:
                    result, error = ph.write4ByteTxRx(port, dxl_id, ADDR_GOAL_POSITION, present)
                    log.append(("stop", result, error))
                    break
            if not abs(max_position_value - present) > DXL_MOVING_STATUS_THRESHOLD:
                break
        else:
            raise AssertionError("no key ended the wait")
    result, error = ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 0)
    log.append(("torque off", result, error))
    port.closePort()
    return log


def ex_reboot(sim: Rdsim, dxl_id: int) -> tuple[int, int]:
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    result, error = ph.reboot(port, dxl_id)
    port.closePort()
    return result, error


def ex_factory_reset(sim: Rdsim, dxl_id: int) -> list[tuple[str, int, int]]:
    """FACTORY_RESET 0x01 (all but the ID), then the factory baud, the baud number read and
    written back, read again at the example's baud."""
    factory_baud, new_baudnum = 1_000_000, 3  # the board's factory 1 Mbps, and its Baud Rate (8) code
    port, ph = _port(sim), sdk.PacketHandler(2.0)
    log: list[tuple[str, int, int]] = []
    result, error = ph.factoryReset(port, dxl_id, 0x01)
    log.append(("factory reset", result, error))
    time.sleep(2.0)
    assert port.setBaudRate(factory_baud)
    baudnum, result, error = ph.read1ByteTxRx(port, dxl_id, ADDR_BAUDRATE)
    log.append(("baud read", result, baudnum))
    result, error = ph.write1ByteTxRx(port, dxl_id, ADDR_BAUDRATE, new_baudnum)
    log.append(("baud write", result, error))
    assert port.setBaudRate(BAUDRATE)
    time.sleep(0.2)
    baudnum, result, error = ph.read1ByteTxRx(port, dxl_id, ADDR_BAUDRATE)
    log.append(("baud read", result, baudnum))
    port.closePort()
    return log


def ex_multi_port(sims: tuple[Rdsim, Rdsim], ids: tuple[int, int], keys: Keys) -> list[tuple[int, int, int]]:
    """Two ports, one servo on each, moved together."""
    ph = sdk.PacketHandler(2.0)
    ports = (_port(sims[0]), _port(sims[1]))
    for port, dxl_id in zip(ports, ids, strict=True):
        assert ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 1) == (sdk.COMM_SUCCESS, 0)

    def send(goal: int) -> None:
        for port, dxl_id in zip(ports, ids, strict=True):
            assert ph.write4ByteTxRx(port, dxl_id, ADDR_GOAL_POSITION, goal) == (sdk.COMM_SUCCESS, 0)

    def read(goal: int) -> tuple[int, int, int] | None:
        p1, r1, e1 = ph.read4ByteTxRx(ports[0], ids[0], ADDR_PRESENT_POSITION)
        p2, r2, e2 = ph.read4ByteTxRx(ports[1], ids[1], ADDR_PRESENT_POSITION)
        if (r1, r2) != (sdk.COMM_SUCCESS, sdk.COMM_SUCCESS):
            return None
        assert (e1, e2) == (0, 0)
        return (goal, p1, p2) if _there(goal, p1, p2) else None

    out = _back_and_forth(keys, send, read)
    for port, dxl_id in zip(ports, ids, strict=True):
        assert ph.write1ByteTxRx(port, dxl_id, ADDR_TORQUE_ENABLE, 0) == (sdk.COMM_SUCCESS, 0)
        port.closePort()
    return out


# --- the tests -----------------------------------------------------------------------------------


def _clean(*sims: Rdsim) -> None:
    """What the board did stays strict: no byte dropped or stuck in its harness."""
    for sim in sims:
        st = sim.stats()
        assert st["dropped"] == 0 and st["stuck"] == 0, st


TWO_MOVES = ["k", "k", ESC]  # a key per move (there and back), then ESC


def _arrived(rows: Sequence[Sequence[int]]) -> None:
    assert [r[0] for r in rows] == [DXL_MINIMUM_POSITION_VALUE, DXL_MAXIMUM_POSITION_VALUE]
    for row in rows:
        assert abs(row[1] - row[0]) <= DXL_MOVING_STATUS_THRESHOLD


def test_ping_and_broadcast_ping(sim: Rdsim) -> None:
    assert ex_ping(sim, 1) == (MODEL_NUMBER, sdk.COMM_SUCCESS, 0)
    assert ex_ping(sim, 12)[:2] == (MODEL_NUMBER, sdk.COMM_SUCCESS)
    found, result = ex_broadcast_ping(sim)
    assert result == sdk.COMM_SUCCESS
    assert sorted(found) == list(range(1, 13))
    assert all(v == [MODEL_NUMBER, 1] for v in found.values())
    _clean(sim)


def test_read_write(sim: Rdsim) -> None:
    _arrived(ex_read_write(sim, 1, Keys(TWO_MOVES)))
    _clean(sim)


@pytest.mark.parametrize("fast", [False, True], ids=["sync_read_write", "fast_sync_read"])
def test_sync_examples(sim: Rdsim, fast: bool) -> None:
    rows = _sync_loop(sim, (1, 2), Keys(TWO_MOVES), fast)
    _arrived(rows)
    for goal, p1, p2 in rows:
        assert abs(p2 - goal) <= DXL_MOVING_STATUS_THRESHOLD and abs(p1 - goal) <= DXL_MOVING_STATUS_THRESHOLD
    _clean(sim)


@pytest.mark.parametrize("fast", [False, True], ids=["bulk_read_write", "fast_bulk_read"])
def test_bulk_examples(sim: Rdsim, fast: bool) -> None:
    rows = _bulk_loop(sim, (1, 2), Keys(TWO_MOVES), fast)
    _arrived(rows)
    assert [led for _g, _p, led in rows] == [0, 1]  # the bulk write reached the second servo's LED
    _clean(sim)


def test_indirect_address(sim: Rdsim) -> None:
    rows = ex_indirect_address(sim, 1, Keys(TWO_MOVES))
    _arrived(rows)
    assert [(m, led) for _g, _p, m, led in rows] == [(0, 0), (0, 1)]
    _clean(sim)


def test_clear_multi_turn(sim: Rdsim) -> None:
    """The board has no extended position mode: Operating Mode 4 and a 256-turn goal are refused
    (Data Range, Data Limit), the servo holds; SPACE stops it and CLEAR is answered."""
    log = ex_clear_multi_turn(sim, 1, Keys(["k", SPACE, ESC], hit_after=3))
    assert log[0] == ("operating mode 4", sdk.COMM_SUCCESS, 4)  # Data Range Error
    assert log[1] == ("torque on", sdk.COMM_SUCCESS, 0)
    assert log[2] == ("goal", sdk.COMM_SUCCESS, 6)  # Data Limit Error (beyond Max Position Limit)
    assert log[3] == ("stop", sdk.COMM_SUCCESS, 0)
    assert log[4] == ("clear", sdk.COMM_SUCCESS, 0)
    assert log[5][:2] == ("present", sdk.COMM_SUCCESS)
    assert log[6] == ("torque off", sdk.COMM_SUCCESS, 0)
    _clean(sim)


def test_reboot(sim: Rdsim) -> None:
    assert ex_reboot(sim, 1) == (sdk.COMM_SUCCESS, 0)
    assert ex_ping(sim, 1)[:2] == (MODEL_NUMBER, sdk.COMM_SUCCESS)
    _clean(sim)


def test_factory_reset(sim: Rdsim) -> None:
    log = ex_factory_reset(sim, 1)
    assert log == [
        ("factory reset", sdk.COMM_SUCCESS, 0),
        ("baud read", sdk.COMM_SUCCESS, 3),
        ("baud write", sdk.COMM_SUCCESS, 0),
        ("baud read", sdk.COMM_SUCCESS, 3),
    ]


def test_multi_port(make_sim: Callable[..., Rdsim]) -> None:
    sims = (make_sim(), make_sim())
    rows = ex_multi_port(sims, (1, 2), Keys(TWO_MOVES))
    _arrived(rows)
    _clean(*sims)
