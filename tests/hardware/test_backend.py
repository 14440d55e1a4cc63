"""DynamixelBackend's parts on the virtual bus: a lost port is recognised by its type, and the
servo group decodes what one group read returned."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest

from robodance.backends.dynamixel.backend import DynamixelBackend
from robodance.backends.dynamixel.bus import DxlBus
from robodance.backends.dynamixel.common import name_servos
from robodance.backends.dynamixel.group import ServoGroup
from robodance.backends.dynamixel.tables import Reg, load_model
from robodance.backends.vbus import VBus
from robodance.errors import BusError, PortLost
from robodance.robot.config import RobotConfig

serial_group = pytest.mark.xdist_group("serial")


@serial_group
def test_an_unplugged_adapter_raises_port_lost(robot: RobotConfig, make_vbus: Callable[..., VBus]) -> None:
    vb = make_vbus(robot)
    with DxlBus(vb.port, robot.bus.baud) as bus:
        assert bus.ping(1) is not None
        vb.unplug()
        with pytest.raises(PortLost, match=r"^lost the serial port .* unplugged or lost power$") as info:
            bus.ping(1)
        assert isinstance(info.value, BusError)  # the CLI's one-line error contract still holds


@pytest.fixture
def armed(robot: RobotConfig, make_vbus: Callable[..., VBus]) -> Iterator[tuple[VBus, DynamixelBackend]]:
    """A virtual bus and a backend on it, connected and armed at the present pose."""
    vb = make_vbus(robot)
    be = DynamixelBackend(robot, vb.port)
    be.connect()
    try:
        be.arm(be.present_positions())
        yield vb, be
    finally:
        be.bus.close()


@serial_group
def test_stop_on_a_lost_port_gives_up_on_every_servo_at_once(armed: tuple[VBus, DynamixelBackend]) -> None:
    vb, be = armed
    vb.unplug()
    with pytest.raises(BusError, match="stop \\(hold\\) incomplete: lost the serial port") as info:
        be.stop("hold")
    # One failure, not one per servo: the first PortLost ends the attempt for all of them.
    assert "more)" not in str(info.value)
    assert be.unreached == sorted(be.ids)


@serial_group
def test_group_decodes_every_servo_or_some(robot: RobotConfig, make_vbus: Callable[..., VBus]) -> None:
    vb = make_vbus(robot)
    models = [load_model(j.servo_model) for j in robot.joints]
    ids = [j.servo_id for j in robot.joints]
    want = {i: 1000 + 37 * k for k, i in enumerate(ids)}
    for i, t in want.items():
        vb.servo(i).pos = float(t)
        vb.servo(i).refresh_present()
    with DxlBus(vb.port, robot.bus.baud) as bus:
        group = ServoGroup(bus, ids, models, robot.joint_names)
        item = group.item(Reg.PRESENT_POSITION)
        res = group.read(item.address, item.size)
        assert group.decode(Reg.PRESENT_POSITION, res, item.address) == [float(want[i]) for i in ids]
        some = ids[::3]
        assert group.decode(Reg.PRESENT_POSITION, res, item.address, some) == [float(want[i]) for i in some]
        assert np.all([group.label(i).startswith(f"servo {i} (") for i in ids])


def test_name_servos_names_a_few_and_counts_many() -> None:
    def label(i: int) -> str:
        return f"servo {i} (j{i})"

    assert name_servos([3], label) == "servo 3 (j3)"
    assert name_servos([3, 4], label) == "servo 3 (j3), servo 4 (j4)"
    assert name_servos(list(range(1, 11)), label) == "10 servos (IDs 1-10)"
    assert name_servos([1, 3, 5, 7, 9, 11], label) == "6 servos (IDs 1, 3, 5, 7, ...)"
    assert name_servos([9, 1, 2, 3], label) == "4 servos (IDs 1-3, 9)"


@serial_group
def test_a_watchdog_stop_of_every_servo_is_one_short_line(
    robot: RobotConfig, armed: tuple[VBus, DynamixelBackend]
) -> None:
    """Like the low-voltage summary: a count and a few IDs, not every servo with its joint."""
    vb, be = armed
    for i in be.ids:
        vb.servo(i).poke(Reg.BUS_WATCHDOG, 0xFF)  # every servo's watchdog has tripped
    with pytest.raises(BusError, match="stopped by the Bus Watchdog") as info:
        be.advance(0.0)  # the slow status read of the first tick sees them
    msg = str(info.value)
    assert len(be.ids) > 2 and msg.startswith(f"{len(be.ids)} servos (IDs ")
    assert msg.startswith(f"{name_servos(be.ids, be.label)} stopped by the Bus Watchdog")
    assert not any(j in msg for j in robot.joint_names)
    assert len(msg) < 200


@serial_group
def test_a_host_stalled_past_the_deadline_still_reads_the_answers_waiting(
    robot: RobotConfig, make_vbus: Callable[..., VBus], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Fault injection: the host is descheduled (a loaded machine, a GC pause) right after it sends
    a Sync Read, and wakes past the read's deadline. The servos answered in time: their status
    packets wait in the host's own buffer, and they count (they used to read as silence, and three
    such stalls in a row as a lost bus that stopped the robot)."""
    import threading
    import time as real_time

    from robodance.backends.dynamixel import bus as bus_module

    vb = make_vbus(robot)
    ids = [j.servo_id for j in robot.joints]
    addr = load_model(robot.joints[0].servo_model)[Reg.PRESENT_POSITION]
    with DxlBus(vb.port, robot.bus.baud) as bus:
        assert all(r.data is not None for r in bus.sync_read(addr.address, addr.size, ids).values())
        calls, real, me = {"n": 0}, real_time.perf_counter, threading.get_ident()

        def stalled() -> float:
            if threading.get_ident() == me:  # the host; the virtual bus's own thread keeps time
                calls["n"] += 1
                if calls["n"] == 2:  # the loop's first look at the clock, after the deadline was set
                    real_time.sleep(0.3)  # every servo has answered by now (they answer in < 5 ms)
            return real()

        monkeypatch.setattr(bus_module.time, "perf_counter", stalled)
        got = bus.sync_read(addr.address, addr.size, ids)
        monkeypatch.undo()
        assert calls["n"] >= 2
        assert {i for i, r in got.items() if r.data is not None} == set(ids)
