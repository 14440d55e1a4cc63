"""Joint angles (rad) <-> servo positions (ticks, pulses), per joint.

The robot config defines the mapping (``robodance.robot.config.JointConfig``)::

    angle = direction * (ticks - zero_offset) * 2π / resolution
    ticks = zero_offset + direction * angle * resolution / 2π

``resolution`` comes from the servo model's table (4096 pulses/rev on X-series), ``zero_offset``
(ticks at 0 rad) and ``direction`` (±1) from the config, written by ``robodance calibrate``.
Robodance keeps the servo's own Homing Offset (20) at 0 and Drive Mode reverse bit off, so the
config alone says how a joint is mounted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from robodance._types import F64, I64
from robodance.backends.dynamixel.tables import load_model
from robodance.robot.config import RobotConfig

__all__ = ["JointUnits", "rad_to_ticks", "ticks_to_rad", "zero_offset_for"]

#: Joint indices (positions in the robot's joint order) a conversion applies to; None: all.
Joints = Sequence[int] | None
FloatOrArray = float | F64


def rad_to_ticks(angle: FloatOrArray, zero_offset: FloatOrArray, direction: FloatOrArray,
                 resolution: FloatOrArray) -> FloatOrArray:  # fmt: skip
    """Joint angle in rad -> servo position in ticks (not rounded); scalars or arrays that broadcast."""
    return zero_offset + direction * angle * resolution / (2 * math.pi)


def ticks_to_rad(ticks: FloatOrArray, zero_offset: FloatOrArray, direction: FloatOrArray,
                 resolution: FloatOrArray) -> FloatOrArray:  # fmt: skip
    """Servo position in ticks -> joint angle in rad; scalars or arrays that broadcast."""
    return direction * (ticks - zero_offset) * 2 * math.pi / resolution


def zero_offset_for(ticks: float, angle: float, direction: int, resolution: float) -> int:
    """The ``zero_offset`` that makes a servo at ``ticks`` read as ``angle`` rad (rounded to a tick)."""
    return round(ticks - float(rad_to_ticks(angle, 0, direction, resolution)))


@dataclass(frozen=True)
class JointUnits:
    """Vectorised conversion for a whole robot, arrays in joint order (J,).

    Every method takes ``joints``: the indices of the joints its arrays hold (in that order),
    for a conversion of some of the robot's joints; None (the default) means all of them.

    Attributes:
        zero: (J,) ticks at 0 rad. direction: (J,) ±1. resolution: (J,) ticks per revolution.
    """

    zero: F64
    direction: F64
    resolution: F64

    @classmethod
    def for_robot(cls, robot: RobotConfig) -> JointUnits:
        return cls(
            zero=np.array([j.zero_offset for j in robot.joints], dtype=np.float64),
            direction=np.array([j.direction for j in robot.joints], dtype=np.float64),
            resolution=np.array(
                [load_model(j.servo_model).resolution for j in robot.joints], dtype=np.float64
            ),
        )

    def _of(self, joints: Joints) -> tuple[F64, F64, F64]:
        if joints is None:
            return self.zero, self.direction, self.resolution
        k = list(joints)
        return self.zero[k], self.direction[k], self.resolution[k]

    @property
    def rad_per_tick(self) -> F64:
        """(J,) rad per tick (positive)."""
        return np.asarray(2 * np.pi / self.resolution, dtype=np.float64)

    def ticks(self, q: npt.ArrayLike, joints: Joints = None) -> F64:
        """(..., J) rad -> (..., J) ticks, not rounded."""
        zero, direction, resolution = self._of(joints)
        return np.asarray(rad_to_ticks(np.asarray(q, dtype=np.float64), zero, direction, resolution))

    def to_ticks(self, q: npt.ArrayLike, joints: Joints = None) -> I64:
        """(..., J) rad -> (..., J) int64 ticks, rounded to the nearest tick."""
        return np.rint(self.ticks(q, joints)).astype(np.int64)

    def to_rad(self, ticks: npt.ArrayLike, joints: Joints = None) -> F64:
        """(..., J) ticks -> (..., J) rad."""
        zero, direction, resolution = self._of(joints)
        return np.asarray(ticks_to_rad(np.asarray(ticks, dtype=np.float64), zero, direction, resolution))

    def limits_ticks(self, lower: F64, upper: F64) -> tuple[I64, I64]:
        """Joint limits (J,) rad -> the servo's (Min, Max) Position Limit (J,) ticks.

        A reversed joint (direction -1) swaps them. Rounded inwards, so the servo's limit never
        lies outside the joint's.
        """
        a, b = self.ticks(lower), self.ticks(upper)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        return np.ceil(lo - 1e-9).astype(np.int64), np.floor(hi + 1e-9).astype(np.int64)
