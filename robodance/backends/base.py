"""The ``Backend`` interface: what the play loop needs from a robot, simulated or real.

A backend is a context manager: ``__enter__`` connects, ``__exit__`` closes, and ``close()``
always leaves the robot safe (it applies the stop policy if :meth:`Backend.stop` was not called,
in a ``finally``). The play loop (``robodance.play``) calls, in order::

    read_state()              # torque off: where is the robot?
    arm(q_hold)               # checks, then torque on holding q_hold (never a stale goal)
    send(q); advance(dt)      # per control tick, q already clamped and rate-limited
    read_state()
    stop(policy)              # "hold" (torque on at the present pose) or "relax" (torque off)

Positions are joint angles in rad in the robot config's joint order, shape (J,).
Errors a user can cause (port missing, servo silent, hardware error) raise
:class:`~robodance.errors.BusError`; the play loop then stops the robot and saves telemetry.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

import numpy as np

from robodance._types import F64
from robodance.robot.config import StopPolicy

__all__ = ["Backend", "Connects", "JointState", "prepared_send"]


@dataclass(frozen=True)
class JointState:
    """What a backend measured, in joint order.

    Attributes:
        positions: (J,) rad.
        velocities: (J,) rad/s, if measured.
        efforts: (J,) N·m (simulation) or None.
        currents: (J,) A (servo current, or its load estimate), if measured.
        voltages: (J,) V input voltage, if measured.
        temperatures: (J,) °C, if measured.
        errors: Human-readable hardware errors present now (empty when healthy).
    """

    positions: F64
    velocities: F64 | None = None
    efforts: F64 | None = None
    currents: F64 | None = None
    voltages: F64 | None = None
    temperatures: F64 | None = None
    errors: tuple[str, ...] = field(default_factory=tuple)

    @classmethod
    def at(cls, positions: F64) -> JointState:
        return cls(positions=np.asarray(positions, dtype=np.float64))


@runtime_checkable
class Backend(Protocol):
    """A robot the play loop can drive. See the module docstring for the call order."""

    #: Short name for messages ("sim", "dynamixel /dev/ttyUSB0").
    name: str
    #: Joint names in the order positions are exchanged (must equal the robot config's).
    joint_names: tuple[str, ...]
    #: True when the robot moves in wall-clock time (hardware, or a simulation shown live): the
    #: loop then paces itself; False when :meth:`advance` advances simulated time as fast as
    #: it can.
    realtime: bool

    def connect(self) -> None:
        """Open the connection and check the robot matches its config. Torque stays off."""

    def arm(self, hold: F64) -> None:
        """Check for errors, set the goal to ``hold`` (rad), then enable torque."""

    def send(self, positions: F64) -> None:
        """Command goal positions (J,) rad. Already clamped and rate-limited by the caller."""

    def advance(self, dt: float) -> None:
        """Let ``dt`` s of robot time pass (simulation steps; no-op on hardware)."""

    def read_state(self) -> JointState:
        """Measure the robot now."""

    def stop(self, policy: StopPolicy) -> None:
        """Stop moving: ``"hold"`` keeps torque on at the present pose, ``"relax"`` turns it off."""

    def close(self) -> None:
        """Release the robot safely (stop policy if not yet stopped) and the connection."""

    def __enter__(self) -> Backend: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


class Connects:
    """The context-manager half of :class:`Backend`, for a backend to inherit: ``with`` connects
    and always closes (``close()`` applies the stop policy when the loop did not stop)."""

    def connect(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        self.connect()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def prepared_send(backend: Backend, positions: F64) -> Callable[[], None]:
    """``backend.send(positions)`` in two steps: what can be done before the write (clamping,
    units, the packet) now, where the backend can (its ``prepare``, the Dynamixel backends), and
    the write when the returned function is called; other backends send then."""
    prepare = getattr(backend, "prepare", None)
    if prepare is not None:
        go: Callable[[], None] = prepare(positions)
        return go
    return functools.partial(backend.send, positions)
