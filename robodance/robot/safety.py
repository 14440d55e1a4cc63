"""Backend-independent safety: clamp every command to the robot's limits, bound its rate, and plan
the ramp into the first pose.

Every position a backend is asked to reach goes through a :class:`CommandLimiter` first, so an
out-of-limit goal or a jump faster than a joint's speed limit can never be sent, whatever the
choreography, the retargeter or a bug upstream produced.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from robodance._types import F64
from robodance.errors import InfeasibleError
from robodance.robot.config import RobotConfig

__all__ = ["START_TOLERANCE", "CommandLimiter", "check_start", "clamp", "plan_ramp"]


#: How far (rad) a joint may sit outside its limits before play refuses to arm (about 8.6°).
#: Within it, the first goal is the nearest in-limit position: a small, slow step.
START_TOLERANCE: Final[float] = 0.15

# Peak of the derivative of the minimum-jerk profile 10τ³ - 15τ⁴ + 6τ⁵ on [0, 1] (at τ = 1/2).
_MIN_JERK_PEAK: Final[float] = 1.875


def clamp(q: F64, robot: RobotConfig) -> F64:
    """(..., J) positions clipped into ``[robot.lower, robot.upper]``."""
    return np.clip(q, robot.lower, robot.upper)


class CommandLimiter:
    """Turns targets into commands that respect position limits and speed limits.

    Each call returns ``clip(last + clip(target_clamped - last, ±v_max·dt))``: the command is
    inside the joint limits and moves no joint faster than its ``max_speed``.

    Args:
        robot: Supplies limits (J,) in rad and speed limits (J,) in rad/s.
        dt: Control period in s.
        speed_scale: Fraction of ``max_speed`` allowed (e.g. 0.9 leaves headroom).
    """

    def __init__(self, robot: RobotConfig, dt: float, *, speed_scale: float = 1.0) -> None:
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.lower = robot.lower
        self.upper = robot.upper
        self.max_step = robot.max_speed * speed_scale * dt  # (J,) rad per tick
        self.last: F64 | None = None

    def reset(self, q: F64) -> None:
        """Start from ``q`` (typically the measured position, clamped)."""
        self.last = np.clip(np.asarray(q, dtype=np.float64), self.lower, self.upper)

    def __call__(self, target: F64) -> F64:
        t = np.clip(np.asarray(target, dtype=np.float64), self.lower, self.upper)
        if self.last is None:
            self.last = t
            return t.copy()
        step = np.clip(t - self.last, -self.max_step, self.max_step)
        cmd = np.clip(self.last + step, self.lower, self.upper)
        self.last = cmd
        return cmd.copy()


def check_start(q_present: F64, robot: RobotConfig, *, tolerance: float = START_TOLERANCE) -> None:
    """Refuse to arm when a joint is far outside its limits (bad calibration or config)."""
    below = robot.lower - q_present
    above = q_present - robot.upper
    for i, j in enumerate(robot.joints):
        off = max(below[i], above[i])
        if off > tolerance:
            raise InfeasibleError(
                f"joint {j.name} (servo {j.servo_id}) is at {q_present[i]:.3f} rad, "
                f"{off:.3f} rad outside its limits [{j.min}, {j.max}]: check its calibration "
                "(zero_offset, direction) or move it by hand while torque is off"
            )


def plan_ramp(q_from: F64, q_to: F64, peak_speed: float | F64, dt: float) -> F64:
    """A minimum-jerk move from ``q_from`` to ``q_to`` sampled every ``dt``.

    The duration is chosen so that no joint exceeds ``peak_speed`` (rad/s, scalar or (J,)).
    Returns (K, J) positions for t = dt, 2·dt, ..., T (the last row is ``q_to``); K ≥ 1.
    """
    q0 = np.asarray(q_from, dtype=np.float64)
    q1 = np.asarray(q_to, dtype=np.float64)
    v = np.broadcast_to(np.asarray(peak_speed, dtype=np.float64), q0.shape)
    if np.any(v <= 0):
        raise ValueError("peak_speed must be > 0")
    duration = float(np.max(_MIN_JERK_PEAK * np.abs(q1 - q0) / v, initial=0.0))
    k = max(1, math.ceil(duration / dt - 1e-9))
    tau = np.arange(1, k + 1, dtype=np.float64) / k
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    out = q0 + s[:, None] * (q1 - q0)
    out[-1] = q1  # exactly, not up to rounding
    return out
