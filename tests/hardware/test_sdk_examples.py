"""The virtual bus against the ROBOTIS Protocol 2.0 example programs (DynamixelSDK
``python/tests/protocol2_0``), as they drive an XL430: the same instructions, addresses and
sequences, through dynamixel_sdk, changed only in port, baud rate and ID."""

from __future__ import annotations

from collections.abc import Callable

import dynamixel_sdk as sdk
import pytest

from robodance.backends.dynamixel.protocol import CommError
from robodance.backends.vbus import VBus
from robodance.robot.config import RobotConfig
from tests.sdk_slack import add_timeout_slack

pytestmark = pytest.mark.xdist_group("serial")

DXL_ID = 3  # an XL430-W250 of robodancer
ADDR_TORQUE_ENABLE, ADDR_LED, ADDR_GOAL_POSITION, ADDR_MOVING, ADDR_PRESENT_POSITION = 64, 65, 116, 122, 132
ADDR_OPERATING_MODE, ADDR_MAX_POSITION_LIMIT, ADDR_MIN_POSITION_LIMIT = 11, 48, 52
EXTENDED_POSITION_CONTROL_MODE = 4


@pytest.fixture
def sdk_port(robot: RobotConfig, make_vbus: Callable[..., VBus]):  # type: ignore[no-untyped-def]
    vb = make_vbus(robot)
    port = add_timeout_slack(sdk.PortHandler(vb.port))
    assert port.openPort() and port.setBaudRate(1_000_000)
    yield vb, port, sdk.PacketHandler(2.0)
    port.closePort()


def _ok(res: tuple[int, int]) -> None:
    assert res == (sdk.COMM_SUCCESS, 0), res


def _signed(value: int) -> int:
    """The SDK reads 4 bytes unsigned; the examples convert Goal/Present Position to signed."""
    return value - (1 << 32) if value >= 1 << 31 else value


def _read_position(port, ph, addr: int) -> int:  # type: ignore[no-untyped-def]
    value, result, error = ph.read4ByteTxRx(port, DXL_ID, addr)
    assert (result, error) == (sdk.COMM_SUCCESS, 0), (result, error)
    return _signed(value)


def _advance(vb: VBus, seconds: float) -> None:
    """Let ``seconds`` pass on the bus's clock at once (a multi-turn move takes seconds)."""
    vb.server._t0 -= seconds


def _move_to(vb: VBus, port, ph, goal: int) -> int:  # type: ignore[no-untyped-def]
    """Write ``goal`` and wait, as the examples do, until Present Position is within their
    threshold (20) and Moving (122) is 0; the bus's clock is moved on meanwhile. Returns the
    Present Position."""
    _ok(ph.write4ByteTxRx(port, DXL_ID, ADDR_GOAL_POSITION, goal))

    def arrived() -> bool:
        _advance(vb, 0.5)
        present = _read_position(port, ph, ADDR_PRESENT_POSITION)
        return abs(goal - present) <= 20 and ph.read1ByteTxRx(port, DXL_ID, ADDR_MOVING)[0] == 0

    _run_until(arrived, vb)
    return _read_position(port, ph, ADDR_PRESENT_POSITION)


def _run_until(step: Callable[[], bool], vb: VBus, limit: int = 400) -> int:
    """The examples' ``while 1: ... if done: break`` loop, with a bound instead of forever."""
    for k in range(limit):
        if step():
            return k
    raise AssertionError(f"the example would wait forever (after {limit} rounds)")


def test_indirect_address_example(sdk_port) -> None:  # type: ignore[no-untyped-def]
    """indirect_address.py: Goal Position and LED written through Indirect Data 224-228, Present
    Position and Moving read through 229-233, with GroupSyncWrite and GroupSyncRead."""
    vb, port, ph = sdk_port
    addr_indirect_write, addr_indirect_read = 168, 178
    data_write, data_read = 224, 229
    _ok(ph.write1ByteTxRx(port, DXL_ID, ADDR_TORQUE_ENABLE, 0))
    for k, target in enumerate([116, 117, 118, 119, ADDR_LED]):
        _ok(ph.write2ByteTxRx(port, DXL_ID, addr_indirect_write + 2 * k, target))
    for k, target in enumerate([132, 133, 134, 135, ADDR_MOVING]):
        _ok(ph.write2ByteTxRx(port, DXL_ID, addr_indirect_read + 2 * k, target))
    _ok(ph.write1ByteTxRx(port, DXL_ID, ADDR_TORQUE_ENABLE, 1))
    write = sdk.GroupSyncWrite(port, ph, data_write, 5)
    read = sdk.GroupSyncRead(port, ph, data_read, 5)
    assert read.addParam(DXL_ID)
    for goal, led in ((1500, 1), (2600, 0)):
        write.clearParam()
        assert write.addParam(DXL_ID, [*goal.to_bytes(4, "little"), led])
        assert write.txPacket() == sdk.COMM_SUCCESS
        # The write reached the mapped registers, not only the indirect bytes.
        assert ph.read4ByteTxRx(port, DXL_ID, ADDR_GOAL_POSITION)[:2] == (goal, sdk.COMM_SUCCESS)
        assert ph.read1ByteTxRx(port, DXL_ID, ADDR_LED)[:2] == (led, sdk.COMM_SUCCESS)

        def arrived(goal: int = goal) -> bool:
            _advance(vb, 0.5)  # the bus's clock, not the host's speed, decides when the servo gets there
            assert read.txRxPacket() == sdk.COMM_SUCCESS
            assert read.isAvailable(DXL_ID, data_read, 4) and read.isAvailable(DXL_ID, data_read + 4, 1)
            present = read.getData(DXL_ID, data_read, 4)
            moving = read.getData(DXL_ID, data_read + 4, 1)
            return abs(goal - present) <= 20 and moving == 0

        _run_until(arrived, vb)
    assert abs(vb.servo(DXL_ID).pos - 2600) <= 20


def test_indirect_writes_keep_the_target_registers_rules(sdk_port) -> None:  # type: ignore[no-untyped-def]
    vb, port, ph = sdk_port
    s = vb.servo(DXL_ID)
    for k, target in enumerate([116, 117, 118, 119]):
        _ok(ph.write2ByteTxRx(port, DXL_ID, 168 + 2 * k, target))
    # Indirect Address takes 64-661 only: EEPROM (Operating Mode, 11) cannot be mapped at all.
    assert ph.write2ByteTxRx(port, DXL_ID, 168 + 8, ADDR_OPERATING_MODE) == (
        sdk.COMM_SUCCESS,
        CommError.DATA_RANGE,
    )
    # Goal beyond Max Position Limit (48): Data Limit Error, as a direct write would get.
    limit = ph.read4ByteTxRx(port, DXL_ID, ADDR_MAX_POSITION_LIMIT)[0]
    before = s.get_addr(ADDR_GOAL_POSITION, 4)
    assert ph.write4ByteTxRx(port, DXL_ID, 224, limit + 100) == (sdk.COMM_SUCCESS, CommError.DATA_LIMIT)
    assert s.get_addr(ADDR_GOAL_POSITION, 4) == before
    # Only half of Goal Position mapped by a 2-byte write: a partial register, Data Length Error.
    assert ph.write2ByteTxRx(port, DXL_ID, 224, 100)[1] == CommError.DATA_LENGTH
    # A read-only register (Moving, 122) mapped for writing: Access Error, nothing changes.
    _ok(ph.write2ByteTxRx(port, DXL_ID, 168 + 8, ADDR_MOVING))
    assert ph.write1ByteTxRx(port, DXL_ID, 228, 1) == (sdk.COMM_SUCCESS, CommError.ACCESS)
    assert s.get_addr(ADDR_MOVING, 1) == 0
    # A valid goal through the indirect bytes is accepted and lands at 116.
    _ok(ph.write4ByteTxRx(port, DXL_ID, 224, limit - 100))
    assert s.get_addr(ADDR_GOAL_POSITION, 4) == limit - 100


def _extended_mode(port, ph) -> None:  # type: ignore[no-untyped-def]
    _ok(ph.write1ByteTxRx(port, DXL_ID, ADDR_TORQUE_ENABLE, 0))
    _ok(ph.write1ByteTxRx(port, DXL_ID, ADDR_OPERATING_MODE, EXTENDED_POSITION_CONTROL_MODE))
    _ok(ph.write1ByteTxRx(port, DXL_ID, ADDR_TORQUE_ENABLE, 1))


def test_extended_position_control_example(sdk_port) -> None:  # type: ignore[no-untyped-def]
    """extended_position_control.py: goals far beyond one turn, the Position Limits unused."""
    vb, port, ph = sdk_port
    s = vb.servo(DXL_ID)
    # In Position Control Mode (3) the limits apply: the example's goal is refused.
    _ok(ph.write1ByteTxRx(port, DXL_ID, ADDR_TORQUE_ENABLE, 1))
    assert ph.write4ByteTxRx(port, DXL_ID, ADDR_GOAL_POSITION, 1_048_575)[1] == CommError.DATA_LIMIT
    _extended_mode(port, ph)
    for goal in (1_048_575, -1_048_575):
        _ok(ph.write4ByteTxRx(port, DXL_ID, ADDR_GOAL_POSITION, goal))
        assert _read_position(port, ph, ADDR_GOAL_POSITION) == goal
    # Beyond ±256 turns: Data Range Error.
    assert ph.write4ByteTxRx(port, DXL_ID, ADDR_GOAL_POSITION, 1_048_576)[1] == CommError.DATA_RANGE
    assert ph.write4ByteTxRx(port, DXL_ID, ADDR_GOAL_POSITION, -1_048_576)[1] == CommError.DATA_RANGE
    # Three turns and a bit: the servo gets there, and Present Position says so (signed, multi-turn).
    goal = 3 * 4096 + 1000
    present = _move_to(vb, port, ph, goal)
    assert abs(present - goal) <= 20 and abs(s.pos - goal) <= 20


def test_clear_multi_turn_example(sdk_port) -> None:  # type: ignore[no-untyped-def]
    """clear_multi_turn.py: turn several times in Extended Position mode, stop, CLEAR, and
    Present Position is back within one turn at the same angle."""
    vb, port, ph = sdk_port
    s = vb.servo(DXL_ID)
    _extended_mode(port, ph)
    goal = 2 * 4096 + 1234
    present = _move_to(vb, port, ph, goal)
    assert present > 4096 * 2
    _ok(ph.clearMultiTurn(port, DXL_ID))
    cleared = _read_position(port, ph, ADDR_PRESENT_POSITION)
    assert 0 <= cleared < 4096
    assert cleared == present - 2 * 4096  # the same angle
    # Nothing moves after the clear: the goal shifted with it.
    _advance(vb, 5.0)
    assert abs(_read_position(port, ph, ADDR_PRESENT_POSITION) - cleared) <= 1
    assert _read_position(port, ph, ADDR_GOAL_POSITION) == goal - 2 * 4096
    assert 0 <= s.pos < 4096
    # Negative turns come back into 0-4095 too.
    _move_to(vb, port, ph, -4096 - 500)
    _ok(ph.clearMultiTurn(port, DXL_ID))
    assert _read_position(port, ph, ADDR_PRESENT_POSITION) == pytest.approx(4096 - 500, abs=20)


def test_clear_multi_turn_while_moving_fails(sdk_port) -> None:  # type: ignore[no-untyped-def]
    vb, port, ph = sdk_port
    _extended_mode(port, ph)
    _ok(ph.write4ByteTxRx(port, DXL_ID, ADDR_GOAL_POSITION, 40_000))
    _advance(vb, 0.2)  # on its way
    before = _read_position(port, ph, ADDR_PRESENT_POSITION)
    assert ph.clearMultiTurn(port, DXL_ID) == (sdk.COMM_SUCCESS, CommError.RESULT_FAIL)
    assert _read_position(port, ph, ADDR_PRESENT_POSITION) >= before  # not cleared
