"""What the Protocol 2.0 and 1.0 backends share (:class:`~.backend.DynamixelBackend`,
:class:`~.backend1.Dynamixel1Backend`): the servos of a robot config on one port, the check that
every servo answers as its model, the set-up that makes each acknowledge writes, the state of a
play (armed, stopped, slow reads), the stop report and ``close``. What a protocol does with its
control table (limits, profile or Moving Speed, watchdog, group reads) stays in its own module."""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from typing import ClassVar

from robodance._types import F64
from robodance.backends.base import Connects, JointState
from robodance.backends.dynamixel.bus import DxlBus
from robodance.backends.dynamixel.tables import ModelSpec, Reg, load_model, model_by_number
from robodance.backends.dynamixel.units import JointUnits
from robodance.errors import BusError, ConfigError
from robodance.robot.config import RobotConfig, StopPolicy

__all__ = ["ServoBackend"]

log = logging.getLogger(__name__)


class ServoBackend(Connects):
    """The servos of ``robot`` on serial port ``port``, for a protocol's backend to build on: it
    says which :attr:`PROTOCOL` it speaks through which :attr:`BUS`, and checks what its
    protocol needs of the config in :meth:`_check_config`.

    Args:
        robot: The robot config (IDs, models, calibration, limits, bus settings, stop policy).
        port: Serial device (``/dev/ttyUSB0``, or a pty from ``robodance vbus``).
        baud: Bit rate (default: the config's ``[bus] baud``).
        retries: Tries per bus operation before giving up with a BusError.
        status_rate: Hz of the slow reads (velocity, current, voltage, temperature, ...).
    """

    realtime = True
    PROTOCOL: ClassVar[float]
    BUS: ClassVar[type[DxlBus]]

    def __init__(
        self,
        robot: RobotConfig,
        port: str,
        *,
        baud: int | None = None,
        retries: int = 3,
        status_rate: float = 5.0,
    ) -> None:
        if robot.bus.protocol != self.PROTOCOL:
            raise ConfigError(self._wrong_protocol(robot))
        self.robot = robot
        self.name = (
            f"dynamixel {port}"
            if self.PROTOCOL == 2.0
            else f"dynamixel (protocol {self.PROTOCOL:.1f}) {port}"
        )
        self.joint_names = robot.joint_names
        self.ids = [j.servo_id for j in robot.joints]
        self.models: list[ModelSpec] = [load_model(j.servo_model) for j in robot.joints]
        self.units = JointUnits.for_robot(robot)
        self.min_ticks, self.max_ticks = self.units.limits_ticks(robot.lower, robot.upper)
        self.bus = self.BUS(port, baud or robot.bus.baud, retries=retries)
        self.slow_every = max(1, round(robot.control_rate / status_rate))
        self._armed = False
        self._stopped: StopPolicy | None = None
        self._ticks = 0
        self._slow: dict[str, F64 | None] = dict.fromkeys(
            ("velocities", "currents", "voltages", "temperatures")
        )
        #: Firmware version of each servo, from its PING.
        self.firmware: dict[int, int] = {}
        #: Torque was turned on at some point (so a fault needs a stop).
        self.was_armed = False
        #: Servos the last :meth:`stop` could not reach.
        self.unreached: list[int] = []
        #: The first failure of the last :meth:`stop`, if it could not reach every servo.
        self.stop_error: str | None = None
        self._check_config()

    def _state(self, positions: F64, errors: tuple[str, ...]) -> JointState:
        """Positions read this tick, with the slow readings (velocity, current, voltage,
        temperature) of the last slow tick."""
        return JointState(
            positions=positions,
            velocities=self._slow["velocities"],
            currents=self._slow["currents"],
            voltages=self._slow["voltages"],
            temperatures=self._slow["temperatures"],
            errors=errors,
        )

    def send(self, positions: F64) -> None:
        self.prepare(positions)()

    def prepare(self, positions: F64) -> Callable[[], None]:
        """:meth:`send` in two steps: the goal packet built now (clamped again, in ticks, as the
        SDK's Sync Write group builds it), written when the returned function is called (an
        ensemble builds every robot's goals first, then writes them back to back)."""
        if not self._armed:
            raise BusError("goal sent before arm(): refusing (torque is off)")
        address, size = self._goal_item()
        ticks = self._goal_ticks(positions)
        packet = self.bus.sync_write_packet(address, size, dict(zip(self.ids, ticks, strict=True)))
        return functools.partial(self.bus.write_packet, packet, "sending the goal positions")

    def torque_off(self) -> list[int]:
        """Torque off on every servo (each write acknowledged); returns the IDs that had it on."""
        on = []
        for dxl_id, spec in zip(self.ids, self.models, strict=True):
            if self.bus.read(dxl_id, spec[Reg.TORQUE_ENABLE]):
                on.append(dxl_id)
                self._before_torque_off(dxl_id, spec)
                self.bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 0)
        return on

    def _before_torque_off(self, dxl_id: int, spec: ModelSpec) -> None:
        """What a protocol writes before torque goes off (2.0: the Bus Watchdog cleared)."""

    def _goal_item(self) -> tuple[int, int]:
        """Address and size of Goal Position in the servos' control table."""
        raise NotImplementedError

    def _goal_ticks(self, q: F64) -> list[int]:
        """Goal ticks of every servo for angles ``q`` (J,) rad, clamped."""
        raise NotImplementedError

    def _wrong_protocol(self, robot: RobotConfig) -> str:
        return f"{robot.path}: [bus] protocol {robot.bus.protocol}: this backend speaks Protocol {self.PROTOCOL:.1f}"

    def _check_config(self) -> None:
        """Refuse what the protocol cannot drive (ConfigError); the servos are known by now."""

    def _check_tick_limits(self, top: list[float], outside: str, hint: str) -> None:
        """Refuse joint limits that map outside the servos' ticks 0..``top[k]``; ``outside`` says
        where (``{model}`` and ``{top}`` filled in), ``hint`` ends the message."""
        for j, m, lo, hi, t in zip(
            self.robot.joints, self.models, self.min_ticks, self.max_ticks, top, strict=True
        ):
            if lo < 0 or hi > t:
                raise ConfigError(
                    f"{self.robot.path}: joint {j.name} (servo {j.servo_id}): limits [{j.min}, {j.max}] rad map to "
                    f"ticks [{lo}, {hi}], outside {outside.format(model=m.name, top=t)}; check zero_offset and "
                    f"direction{hint}"
                )

    def label(self, dxl_id: int) -> str:
        """``"servo 3 (r_elbow)"``."""
        return f"servo {dxl_id} ({self.joint_names[self.ids.index(dxl_id)]})"

    # --- connect ----------------------------------------------------------------------------

    def open_checked(self) -> None:
        """Open the port and check every servo answers as its model. Writes nothing."""
        self.bus.open()
        try:
            self._check_servos()
        except BaseException:
            self.bus.close()
            raise

    def _check_servos(self) -> None:
        raise NotImplementedError

    def _ping_models(self) -> tuple[list[int], list[str]]:
        """PING every servo: (the IDs that did not answer, a problem for each that answers as
        another model). Keeps each servo's firmware version in :attr:`firmware`."""
        missing: list[int] = []
        wrong: list[str] = []
        for dxl_id, spec in zip(self.ids, self.models, strict=True):
            found = self.bus.ping(dxl_id)
            if found is None:
                missing.append(dxl_id)
                continue
            number, fw = found
            self.firmware[dxl_id] = fw
            if number != spec.number:
                other = model_by_number(number)
                what = (
                    f"{other.name} (model {number})"
                    if other
                    else f"model number {number} (no robodance table)"
                )
                wrong.append(
                    f"{self.label(dxl_id)} answers as {what}, but {self.robot.path or self.robot.name} says "
                    f"{spec.name} (model {spec.number}); fix its servo_model or the servo's ID"
                )
        return missing, wrong

    def _acknowledge_writes(self) -> None:
        """Status Return Level 2 on every servo, so that each write below is acknowledged."""
        for dxl_id, spec in zip(self.ids, self.models, strict=True):
            # A servo at Status Return Level < 2 would not acknowledge writes (and at level 0 not
            # even this read: then it is set blind, as it answers nothing anyway).
            try:
                level = self.bus.read(dxl_id, spec[Reg.STATUS_RETURN_LEVEL], retries=1)
            except BusError:
                level = 0
            if level < 2:
                self.bus.write_no_reply(dxl_id, spec[Reg.STATUS_RETURN_LEVEL], 2)

    # --- stop, close ----------------------------------------------------------------------------

    def stop(self, policy: StopPolicy) -> None:
        raise NotImplementedError

    def _stop_report(self, policy: StopPolicy, failures: list[str], unreached: list[int], after: str) -> None:
        """Keep what the stop reached; raise when it missed a servo (``after``: what stops those)."""
        self._armed = policy == "hold"
        self.unreached = sorted(set(unreached))
        self.stop_error = failures[0] if failures else None
        if failures:
            raise BusError(
                f"stop ({policy}) incomplete: {failures[0]}"
                + (f" (and {len(failures) - 1} more)" if len(failures) > 1 else "")
                + f"; {after}"
            )
        log.info("stopped: %s", "holding the pose (torque on)" if policy == "hold" else "torque off")

    def close(self) -> None:
        """Stop by the config's policy if the loop did not, then release the port. Never raises
        for an unreachable robot (logged)."""
        try:
            if self._armed and self._stopped is None and self.bus.is_open:
                try:
                    self.stop(self.robot.stop_policy)
                except BusError as e:
                    log.error("%s", e)
        finally:
            self._armed = False
            self.bus.close()
