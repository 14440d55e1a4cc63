"""``robodance vbus``: a virtual Dynamixel Protocol 2.0 bus on a pseudo-terminal.

The servos of a robot config, with their real control tables, answer the real ``dynamixel_sdk``
(or any serial client) through a pty; faults can be injected on demand. Use it in-process::

    with VBus(load_robot("robodancer"), faults=parse_fault("dropout:3@1.0")) as vb:
        run_something_on(vb.port)
        assert not vb.servo(3).torque

or from the command line: ``robodance vbus --robot robodancer --link /tmp/ttyDXL``.

Modules: :mod:`.servo` (one servo: table rules, watchdog, motion), :mod:`.engine` (the
instructions), :mod:`.server` (the pty, wire timing, scheduled faults), :mod:`.faults`.
"""

from __future__ import annotations

import numpy as np

from robodance._types import F64
from robodance.backends.dynamixel.tables import Reg, load_model
from robodance.backends.dynamixel.units import JointUnits
from robodance.backends.vbus.engine import TorqueEvent, VirtualBus
from robodance.backends.vbus.faults import FAULT_HELP, FaultPlan, parse_fault
from robodance.backends.vbus.server import ServedBus, VBusServer
from robodance.backends.vbus.servo import BAUD_RATES, GoalWrite, VirtualServo
from robodance.limits import check_baud
from robodance.robot.config import RobotConfig

__all__ = [
    "FAULT_HELP",
    "FaultPlan",
    "GoalWrite",
    "TorqueEvent",
    "VBus",
    "VBusServer",
    "VirtualBus",
    "VirtualServo",
    "parse_fault",
    "servos_for_robot",
]


def baud_register(baud: int) -> int:
    """The Baud Rate (8) register value for ``baud`` bit/s (57600 when not an X-series rate;
    :class:`VBus` refuses such a rate up front)."""
    for value, rate in BAUD_RATES.items():
        if rate == baud:
            return value
    return 1


def servos_for_robot(
    robot: RobotConfig, *, pose: F64 | None = None, baud: int | None = None, tau: float = 0.03
) -> list[VirtualServo]:
    """Factory-fresh servos with the config's IDs and models, set to the bus baud, at ``pose``
    (rad, default the home pose) as the config's calibration maps it."""
    units = JointUnits.for_robot(robot)
    q = robot.home if pose is None else np.asarray(pose, dtype=np.float64)
    ticks = units.to_ticks(q)
    out = []
    for j, t in zip(robot.joints, ticks, strict=True):
        s = VirtualServo(load_model(j.servo_model), j.servo_id, position=float(t), tau=tau)
        s.poke(Reg.BAUD_RATE, baud_register(baud or robot.bus.baud))
        out.append(s)
    return out


class VBus(ServedBus):
    """A virtual Protocol 2.0 bus for ``robot``, served on a pty (arguments: :class:`ServedBus`)."""

    bus: VirtualBus

    def _bus_baud(self, robot: RobotConfig, baud: int | None) -> int:
        return check_baud(baud or robot.bus.baud, "baud" if baud else f"{robot.name}: bus baud")

    def _make_bus(self, robot: RobotConfig, pose: F64 | None, baud: int, tau: float) -> VirtualBus:
        return VirtualBus(servos_for_robot(robot, pose=pose, baud=baud, tau=tau))

    def servo(self, dxl_id: int) -> VirtualServo:
        return self.bus.servos[dxl_id]

    @property
    def goal_writes(self) -> list[GoalWrite]:
        return self.bus.goal_writes

    @property
    def torque_events(self) -> list[TorqueEvent]:
        return self.bus.torque_events

    def torques(self) -> dict[int, bool]:
        """Torque Enable of every servo, by ID."""
        return {i: s.torque for i, s in self.bus.servos.items()}

    # Fault API (besides silence and overload), callable at any time from another thread.
    def unplug(self) -> None:
        self.server.unplug()

    def set_voltage(self, volts: float) -> None:
        self.server.set_voltage(volts)
