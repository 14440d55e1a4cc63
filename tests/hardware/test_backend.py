"""DynamixelBackend's parts on the virtual bus: a lost port is recognised by its type, and the
servo group decodes what one group read returned."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from robodance.backends.dynamixel.backend import DynamixelBackend
from robodance.backends.dynamixel.bus import DxlBus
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


@serial_group
def test_stop_on_a_lost_port_gives_up_on_every_servo_at_once(
    robot: RobotConfig, make_vbus: Callable[..., VBus]
) -> None:
    vb = make_vbus(robot)
    be = DynamixelBackend(robot, vb.port)
    be.connect()
    try:
        be.arm(be.present_positions())
        vb.unplug()
        with pytest.raises(BusError, match="stop \\(hold\\) incomplete: lost the serial port") as info:
            be.stop("hold")
        # One failure, not one per servo: the first PortLost ends the attempt for all of them.
        assert "more)" not in str(info.value)
        assert be.unreached == sorted(be.ids)
    finally:
        be.bus.close()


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
