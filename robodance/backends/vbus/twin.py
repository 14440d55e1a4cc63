"""The digital twin behind ``robodance vbus --sim``: the robot's MuJoCo model moves as the bus is
driven, and the servos report the simulated positions.

Each time the servos advance, the twin sends their profile trajectories (goal filtered by Profile
Velocity/Acceleration, as the servo's own trajectory generator does) to the simulated position
actuators, steps MuJoCo to the servos' time and writes the simulated joint angles back as the
servos' present positions. So gravity, inertia and the actuator model show up in what the host
reads. MuJoCo has one actuation switch for the whole robot: it is on while any servo has torque.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from robodance.backends.dynamixel.units import JointUnits
from robodance.backends.vbus.engine import VirtualBus
from robodance.backends.vbus.servo import VirtualServo
from robodance.robot.config import RobotConfig

__all__ = ["DigitalTwin"]


class DigitalTwin:
    """Couple ``bus`` (the servos of ``robot``) to a :class:`~robodance.backends.sim.SimBackend`."""

    def __init__(self, robot: RobotConfig, bus: VirtualBus) -> None:
        from robodance.backends.sim import SimBackend

        self.robot = robot
        self.bus = bus
        self.units = JointUnits.for_robot(robot)
        self.sim = SimBackend(robot, realtime=False)
        self.sim.reset(self._angles(lambda s: s.pos))
        self._t = 0.0

    def _angles(self, value: Callable[[VirtualServo], float]) -> npt.NDArray[np.float64]:
        ticks = [value(self.bus.servos[j.servo_id]) for j in self.robot.joints]
        return self.units.to_rad(np.array(ticks, dtype=np.float64))

    def __call__(self, now: float) -> None:
        dt = now - self._t
        if dt <= 0:
            return
        self._t = now
        servos = [self.bus.servos.get(j.servo_id) for j in self.robot.joints]
        torque = any(s is not None and s.torque for s in servos)
        if torque != self.sim.torque_enabled:
            self.sim.set_torque(torque)
        self.sim.send(self._angles(lambda s: s.traj))
        self.sim.advance(dt)
        q = self.sim.read_state().positions
        ticks = self.units.ticks(q)
        for s, t in zip(servos, ticks, strict=True):
            if s is not None:
                s.pos = float(t)
                s.refresh_present()
