"""Protocol 1.0 end to end: the virtual bus against e-Manual packets, the official SDK's 1.0 packet
handler as its client, and the full play loop on AX-12A (single reads) and MX-28 (Bulk Read)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import dynamixel_sdk as sdk
import numpy as np
import pytest

from robodance.backends.dynamixel.backend1 import SHUTDOWN_BITS, Dynamixel1Backend
from robodance.backends.dynamixel.bus1 import DxlBus1
from robodance.backends.dynamixel.protocol1 import Error1, Packet1Parser, status_packet
from robodance.backends.dynamixel.tables import Reg, load_model
from robodance.backends.vbus.protocol1 import VBus1, VirtualBus1, VirtualServo1
from robodance.errors import BusError, ConfigError
from robodance.play import play
from robodance.robot.config import RobotConfig, load_robot
from tests.hardware.conftest import dance
from tests.sdk_slack import add_timeout_slack

REPO = Path(__file__).resolve().parents[2]
AX_ROBOT = REPO / "examples" / "robots" / "robodancer-ax12.toml"
H = bytes.fromhex


pytestmark = pytest.mark.usefixtures("sdk_slack")


@pytest.fixture(scope="module")
def ax_robot() -> RobotConfig:
    return load_robot(AX_ROBOT)


@pytest.fixture(scope="module")
def mx_robot(ax_robot: RobotConfig) -> RobotConfig:
    """The same robot built with MX-28 (1.0 firmware): 4096 units per turn, Bulk Read."""
    joints = tuple(
        dataclasses.replace(j, servo_model="MX-28", zero_offset=2048, max_torque=2.0) for j in ax_robot.joints
    )
    return dataclasses.replace(ax_robot, name="robodancer-mx28", joints=joints)


def _handle(bus: VirtualBus1, request: str) -> list[bytes]:
    (pkt,) = Packet1Parser().feed(H(request))
    return [r.data for r in bus.handle(pkt)]


# --- golden packets: the virtual servos answer the e-Manual's examples byte for byte ----------


def test_emanual_ping_read_write() -> None:
    s = VirtualServo1(load_model("AX-12A"), 1)
    s.temperature = 32.0
    bus = VirtualBus1([s])
    bus.update(0.0)
    assert _handle(bus, "FF FF 01 02 01 FB") == [H("FF FF 01 02 00 FC")]  # ping
    assert _handle(bus, "FF FF 01 04 02 2B 01 CC") == [H("FF FF 01 03 00 20 DB")]  # temperature 32
    assert _handle(bus, "FF FF FE 04 03 03 01 F6") == []  # broadcast write ID := 1: no answer
    assert s.id == 1


def test_emanual_sync_write_sets_four_servos() -> None:
    bus = VirtualBus1([VirtualServo1(load_model("MX-28"), i) for i in range(4)])
    got = _handle(bus, "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12")
    assert got == []
    goals = {i: (s.get(Reg.GOAL_POSITION), s.get(Reg.MOVING_SPEED)) for i, s in bus.servos.items()}
    assert goals == {0: (0x010, 0x150), 1: (0x220, 0x360), 2: (0x030, 0x170), 3: (0x220, 0x380)}


def test_emanual_bulk_read_mx_answers_in_order_and_ax_does_not() -> None:
    a, b = (
        VirtualServo1(load_model("MX-28"), 1, position=100),
        VirtualServo1(load_model("MX-28"), 2, position=300),
    )
    a.poke(Reg.GOAL_POSITION, 0x1234)
    bus = VirtualBus1([a, b])
    got = _handle(bus, "FF FF FE 09 92 00 02 01 1E 02 02 24 1D")  # 2 bytes at 0x1E of 1, at 0x24 of 2
    assert got == [status_packet(1, 0, H("34 12")), status_packet(2, 0, (300).to_bytes(2, "little"))]
    assert got[0] == H("FF FF 01 04 00 34 12 B4")
    ax = VirtualBus1([VirtualServo1(load_model("AX-12A"), 1), VirtualServo1(load_model("AX-12A"), 2)])
    assert _handle(ax, "FF FF FE 09 92 00 02 01 1E 02 02 24 1D") == []


def test_status_carries_fault_bits_and_refusals() -> None:
    s = VirtualServo1(load_model("AX-12A"), 1, position=512)
    bus = VirtualBus1([s])
    s.poke(Reg.CW_ANGLE_LIMIT, 200)
    s.poke(Reg.CCW_ANGLE_LIMIT, 800)
    # Goal outside the angle limits: Angle Limit Error, not taken.
    assert _handle(bus, "FF FF 01 05 03 1E 52 03 83") == [H("FF FF 01 02 02 FA")]
    assert s.get(Reg.GOAL_POSITION) != 0x352
    # Read-only register: Range Error.
    assert _handle(bus, "FF FF 01 05 03 24 00 00 D2") == [H("FF FF 01 02 08 F4")]
    # Bad checksum: Checksum Error. Unknown instruction: Instruction Error.
    assert _handle(bus, "FF FF 01 02 01 FA") == [H("FF FF 01 02 10 EC")]
    assert _handle(bus, "FF FF 01 02 09 F3") == [H("FF FF 01 02 40 BC")]
    # Overload with torque on: the bit in every status; Shutdown (36 has it) turns torque off.
    s.poke(Reg.TORQUE_ENABLE, 1)
    s.overload = True
    assert _handle(bus, "FF FF 01 02 01 FB") == [H("FF FF 01 02 20 DC")]
    bus.update(0.01)
    assert not s.torque and s.get(Reg.TORQUE_LIMIT) == 0


# --- the official SDK's Protocol 1.0 packet handler as the client -----------------------------


def test_sdk_protocol1_client(ax_robot: RobotConfig, make_vbus1: Callable[..., VBus1]) -> None:
    vb = make_vbus1(ax_robot)
    port = add_timeout_slack(sdk.PortHandler(vb.port))
    ph = sdk.PacketHandler(1.0)
    assert port.openPort() and port.setBaudRate(1_000_000)
    try:
        model, result, error = ph.ping(port, 3)
        assert (model, result, error) == (12, sdk.COMM_SUCCESS, 0)
        assert ph.ping(port, 42)[1] == sdk.COMM_RX_TIMEOUT
        result, error = ph.write2ByteTxRx(port, 3, 32, 100)
        assert (result, error) == (sdk.COMM_SUCCESS, 0)
        assert ph.read2ByteTxRx(port, 3, 32)[:2] == (100, sdk.COMM_SUCCESS)
        group = sdk.GroupSyncWrite(port, ph, 30, 2)
        for i in (1, 2):
            group.addParam(i, [0x00, 0x02])
        assert group.txPacket() == sdk.COMM_SUCCESS
        time.sleep(0.05)
        assert vb.servo(1).get(Reg.GOAL_POSITION) == 0x200 == vb.servo(2).get(Reg.GOAL_POSITION)
    finally:
        port.closePort()


def test_bus1_bulk_read_and_silent_servo(mx_robot: RobotConfig, make_vbus1: Callable[..., VBus1]) -> None:
    vb = make_vbus1(mx_robot)
    with DxlBus1(vb.port, 1_000_000) as bus:
        add_timeout_slack(bus._port)
        got = bus.bulk_read([(i, 36, 2) for i in (1, 2, 3)])
        assert all(v is not None for v in got.values())
        assert int.from_bytes(got[2] or b"", "little") == vb.servo(2).get(Reg.PRESENT_POSITION)
        vb.silence(2)
        got = bus.bulk_read([(i, 36, 2) for i in (1, 2, 3)])
        assert got[1] is not None and got[2] is None and got[3] is None


# --- the play loop --------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["ax", "mx"])
def test_full_play_loop_on_a_protocol1_bus(
    kind: str, ax_robot: RobotConfig, mx_robot: RobotConfig, make_vbus1: Callable[..., VBus1]
) -> None:
    robot = ax_robot if kind == "ax" else mx_robot
    vb = make_vbus1(robot)
    for s in vb.bus.servos.values():
        s.poke(Reg.GOAL_POSITION, s.spec.position_max)  # a stale goal from some earlier program
    chor = dance(robot, seconds=0.5)
    with Dynamixel1Backend(robot, vb.port) as be:
        assert be.bulk == (kind == "mx")
        rep = play(chor, robot, be)
    assert rep.completed, rep.stop_reason
    assert rep.ticks >= 0.5 * robot.control_rate
    for k, (j, s) in enumerate(zip(robot.joints, [vb.servo(j.servo_id) for j in robot.joints], strict=True)):
        # The servo was set up to protect itself: angle limits from the joint limits, speed and torque caps.
        lo, hi = be.min_ticks[k], be.max_ticks[k]
        assert (s.get(Reg.CW_ANGLE_LIMIT), s.get(Reg.CCW_ANGLE_LIMIT)) == (lo, hi)
        assert s.get(Reg.MOVING_SPEED) == be.moving_speed(k) > 0
        assert s.get(Reg.TORQUE_LIMIT) == be.torque_limit(k) < 1023
        assert s.get(Reg.SHUTDOWN) & SHUTDOWN_BITS == SHUTDOWN_BITS
        assert s.torque  # stop policy "hold"
        del j
    writes = [w for w in vb.goal_writes if w.accepted]
    # The first goal after the stale one is the present pose (written before torque on).
    first = {w.servo_id: w for w in reversed(writes)}
    for w in first.values():
        assert not w.torque_on
    # Every goal was inside the joint limits.
    for w in writes:
        k = robot.joint_names.index(next(j.name for j in robot.joints if j.servo_id == w.servo_id))
        assert be.min_ticks[k] <= w.ticks <= be.max_ticks[k]
    # The dance reached the servos: tracking within a few degrees.
    assert float(np.max(rep.tracking_rms)) < 0.1


def test_overload_mid_dance_stops_every_servo_by_the_policy(
    ax_robot: RobotConfig, make_vbus1: Callable[..., VBus1]
) -> None:
    vb = make_vbus1(ax_robot)
    chor = dance(ax_robot, seconds=2.0)
    ticks = [0]

    def on_tick(t: float, cmd: Any, state: Any) -> None:
        ticks[0] += 1
        if ticks[0] == 20:
            vb.overload(4)

    with Dynamixel1Backend(ax_robot, vb.port) as be, pytest.raises(BusError, match="servo 4 .*overload"):
        play(chor, ax_robot, be, on_tick=on_tick)
    assert not vb.servo(4).torque  # its Shutdown let go
    assert all(s.torque for i, s in vb.bus.servos.items() if i != 4)  # the others hold


def test_host_stall_without_watchdog_holds_a_limited_pose(
    ax_robot: RobotConfig, make_vbus1: Callable[..., VBus1]
) -> None:
    """1.0 servos have no Bus Watchdog: when the host goes quiet mid-dance they keep the last goal.
    What makes that safe enough is what the backend set: the goal was clamped, Moving Speed and
    Torque Limit cap the servo, and Shutdown lets go of a blocked joint."""
    vb = make_vbus1(ax_robot)
    with Dynamixel1Backend(ax_robot, vb.port) as be:
        be.arm(ax_robot.home)
        far = ax_robot.upper + 1.0  # a wild command: clamped to the limits before the bus
        be.send(far)
        want = dict(zip(be.ids, be._goal_ticks(far), strict=True))
        deadline = time.monotonic() + 10.0  # the bus thread may be slow on a loaded host
        while time.monotonic() < deadline and any(
            vb.servo(i).get(Reg.GOAL_POSITION) != t for i, t in want.items()
        ):
            time.sleep(0.01)
        # The host "dies" here: nothing more is sent. The servos stay where they were told.
        before = {i: s.get(Reg.GOAL_POSITION) for i, s in vb.bus.servos.items()}
        time.sleep(0.3)
        for k, j in enumerate(ax_robot.joints):
            s = vb.servo(j.servo_id)
            assert s.torque and s.get(Reg.GOAL_POSITION) == before[j.servo_id] == want[j.servo_id]
            assert be.min_ticks[k] <= s.get(Reg.GOAL_POSITION) <= be.max_ticks[k]
            assert s.get(Reg.TORQUE_LIMIT) == be.torque_limit(k)
        # A joint blocked while holding overloads and lets go (the servo's own Shutdown).
        vb.overload(3)
        time.sleep(0.1)
        assert not vb.servo(3).torque
        be._stopped = "hold"  # the test host is alive; leave the rest as they are


def test_config_protocol_rules(tmp_path: Path, ax_robot: RobotConfig) -> None:
    assert ax_robot.bus.protocol == 1.0
    text = AX_ROBOT.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("protocol = 1", "protocol = 3").replace("../../sim", str(REPO / "sim")))
    with pytest.raises(ConfigError, match=r"protocol must be 1 or 2"):
        load_robot(bad)
    both = tmp_path / "both.toml"
    both.write_text(
        text.replace("[bus]\n", "[bus]\nprotocol = 2.0\n").replace("../../sim", str(REPO / "sim"))
    )
    with pytest.raises(ConfigError, match=r"\[robot\] protocol = 1 but \[bus\] protocol = 2"):
        load_robot(both)
    # A 2.0 model on a 1.0 bus is refused before the port is opened.
    xl = dataclasses.replace(
        ax_robot, joints=tuple(dataclasses.replace(j, servo_model="XL430-W250") for j in ax_robot.joints)
    )
    with pytest.raises(ConfigError, match="Protocol 2.0 model"):
        Dynamixel1Backend(xl, "/dev/null")
    assert load_robot("robodancer").bus.protocol == 2.0
    assert Error1.describe(0x24).startswith("overheating")
