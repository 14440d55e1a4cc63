"""A fake Backend for play-loop tests: a first-order servo with optional faults."""

from __future__ import annotations

import numpy as np

from robodance.backends.base import Connects, JointState
from robodance.errors import BusError
from robodance.robot.config import RobotConfig, StopPolicy


class FakeBackend(Connects):
    """Joints follow commands with time constant ``tau`` s. Records everything sent."""

    realtime = False

    def __init__(self, robot: RobotConfig, start: np.ndarray | None = None, tau: float = 0.03,
                 fail_after: int | None = None, error_after: int | None = None) -> None:  # fmt: skip
        self.name = "fake"
        self.joint_names = robot.joint_names
        self.q = np.array(robot.home if start is None else start, dtype=np.float64)
        self.goal = self.q.copy()
        self.tau = tau
        self.torque = False
        self.sent: list[np.ndarray] = []
        self.calls: list[str] = []
        self.fail_after = fail_after
        self.error_after = error_after
        self.stopped: StopPolicy | None = None
        self.closed = False

    def connect(self) -> None:
        self.calls.append("connect")

    def arm(self, hold: np.ndarray) -> None:
        self.calls.append("arm")
        self.goal = np.array(hold)
        self.torque = True

    def send(self, positions: np.ndarray) -> None:
        assert self.torque, "goal sent with torque off"
        self.sent.append(np.array(positions))
        self.goal = np.array(positions)
        if self.fail_after is not None and len(self.sent) > self.fail_after:
            raise BusError("servo 3 went silent")

    def advance(self, dt: float) -> None:
        if self.torque:
            self.q = self.q + (self.goal - self.q) * (1 - np.exp(-dt / self.tau))

    def read_state(self) -> JointState:
        errors: tuple[str, ...] = ()
        if self.error_after is not None and len(self.sent) > self.error_after:
            errors = ("servo 4: overload",)
        return JointState(positions=self.q.copy(), errors=errors)

    def stop(self, policy: StopPolicy) -> None:
        self.calls.append(f"stop:{policy}")
        self.stopped = policy
        if policy == "relax":
            self.torque = False

    def close(self) -> None:
        self.closed = True
        if self.stopped is None:
            self.stop("relax")
