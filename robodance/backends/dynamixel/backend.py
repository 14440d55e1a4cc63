"""``DynamixelBackend``: the play loop's :class:`~robodance.backends.base.Backend` on real servos.

Safety, in the order it acts:

1. ``connect``: ping every configured ID (a missing servo, or one that answers as another model,
   stops everything with a message naming it); read Hardware Error Status; with torque off set
   Position mode, Return Delay Time, the position limits 48/52 (from the config's joint limits
   through the calibration) and a velocity-based profile. Nothing moves, torque stays off.
2. ``arm``: goal := the present (clamped) pose, verified by reading it back, *then* torque on:
   never a stale goal. Profile Velocity/Acceleration = the joint's max speed/acceleration, so the
   servo itself refuses to move faster whatever it is sent. Then the Bus Watchdog (98) is armed:
   if the host goes quiet for ``robot.bus.watchdog`` s (crash, freeze, cable), the servos stop.
3. ``send``: every goal is clamped to the config's limits right before it is sent (on top of the
   play loop's CommandLimiter), and again to the servo's 48/52 in ticks; one SYNC_WRITE a tick.
4. ``read_state``: position every tick (Fast Sync Read where every servo has it, else Sync Read);
   ``advance`` (called before the loop waits for its next tick) reads velocity, current or load,
   voltage, temperature and the Bus Watchdog at ``status_rate``, in the slack, so the position
   read stays on time. The Alert bit of any status packet triggers a read of Hardware Error
   Status and a stop; a tripped watchdog stops the dance too.
5. ``stop``/``close``: clear the watchdog, then hold (goal := present, torque on) or relax
   (torque off), each write verified, with retries; ``close`` does this in a ``finally`` when the
   loop did not, and the watchdog covers what a dead host cannot do.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from robodance._types import F64
from robodance.backends.base import JointState
from robodance.backends.dynamixel.backend_base import ServoBackend
from robodance.backends.dynamixel.bus import DxlBus, ReadResult
from robodance.backends.dynamixel.common import format_ids, latency_timer, name_servos, no_servo_answered
from robodance.backends.dynamixel.group import ServoGroup, decode
from robodance.backends.dynamixel.tables import ModelSpec, Reg
from robodance.errors import BusError, ConfigError, PortLost
from robodance.robot.config import RobotConfig, StopPolicy

__all__ = ["DynamixelBackend"]

log = logging.getLogger(__name__)

POSITION_MODE = 3
#: Status block read at the slow cadence: Present Load/Current (126) .. Present Temperature (146).
_BLOCK_START, _BLOCK_LEN = 126, 21
#: Registers read or written for all servos at once: every model must keep them at one address.
_GROUP_REGS = (
    Reg.GOAL_POSITION, Reg.PRESENT_POSITION, Reg.PRESENT_VELOCITY, Reg.PRESENT_INPUT_VOLTAGE,
    Reg.PRESENT_TEMPERATURE, Reg.TORQUE_ENABLE, Reg.BUS_WATCHDOG, Reg.PROFILE_VELOCITY,
    Reg.PROFILE_ACCELERATION,
)  # fmt: skip


class DynamixelBackend(ServoBackend):
    """Dynamixel servos of ``robot`` on serial port ``port``. See the module docstring.

    Args:
        robot: The robot config (IDs, models, calibration, limits, bus settings, stop policy).
        port: Serial device (``/dev/ttyUSB0``, or a pty from ``robodance vbus``).
        fast_sync_read: Use Fast Sync Read where the firmware has it (False: always Sync Read).
        kw: ``baud``, ``retries``, ``status_rate``, as for
            :class:`~robodance.backends.dynamixel.backend_base.ServoBackend` (the slow reads
            include the Bus Watchdog).
    """

    PROTOCOL = 2.0
    BUS = DxlBus

    def __init__(self, robot: RobotConfig, port: str, *, fast_sync_read: bool = True, **kw: Any) -> None:
        super().__init__(robot, port, **kw)
        #: False when some servo reports no position (hobby servos on the RD-PWM12 board): then
        #: Present Position is the board's guess and the start pose is unknown (play does not ramp
        #: from it; the board makes its own slow first move).
        self.start_pose_known = all(m.position_feedback for m in self.models)
        self.servos = ServoGroup(self.bus, self.ids, self.models, self.joint_names)
        self._want_fast = fast_sync_read
        self._last_q = np.zeros(len(self.ids))
        self._alerted: set[int] = set()

    def _wrong_protocol(self, robot: RobotConfig) -> str:
        return f"{robot.path}: [bus] protocol {robot.bus.protocol}: only Protocol 2.0 is supported"

    def _check_config(self) -> None:
        robot = self.robot
        self._check_tick_limits(
            [m.resolution - 1 for m in self.models],
            "the servo's 0-{top} in Position mode",
            " (robodance calibrate)",
        )
        for reg in _GROUP_REGS:  # group reads and writes need one address for all servos
            addrs = {(m[reg].address, m[reg].size) for m in self.models}
            if len(addrs) > 1:
                raise ConfigError(
                    f"{robot.path}: the servo models {', '.join(sorted({m.name for m in self.models}))} "
                    f"keep {reg.value} at different addresses; robodance drives one layout per bus"
                )

    # --- connect ----------------------------------------------------------------------------

    def connect(self) -> None:
        self.open_checked()
        try:
            self._check_hardware_errors()
            self._configure()
        except BaseException:
            self.bus.close()
            raise
        if self.bus.low_latency():
            log.debug("low-latency mode set on %s", self.bus.port_name)
        lat = latency_timer(self.bus.port_name)
        if lat.ms is not None and lat.ms > 2:
            log.warning(
                "%s: USB latency timer is %d ms, which caps the loop at about %d Hz; see `robodance doctor`",
                self.bus.port_name, lat.ms, lat.max_rate_hz,
            )  # fmt: skip

    def _check_servos(self) -> None:
        missing, wrong = self._ping_models()
        where = self.bus.where()
        problems = []
        if missing and len(missing) == len(self.ids):
            problems.append(no_servo_answered(where, self.ids, self.bus.port_name))
        elif missing:
            answered = [i for i in self.ids if i not in missing]
            names = ", ".join(self.servos.label(i) for i in missing)
            problems.append(
                f"{'servos' if len(missing) > 1 else ''} {names} did not answer on {where} "
                f"(servos {format_ids(answered)} did): check {'their' if len(missing) > 1 else 'its'} cable and "
                f"power, and ID and baud with `robodance scan --port {self.bus.port_name} --all-bauds`".strip()
            )
        problems += wrong
        if problems:
            raise BusError("; ".join(p.strip() for p in problems))
        self.servos.fast = self._want_fast and all(
            m.supports_fast_sync_read(self.firmware[i]) for i, m in zip(self.ids, self.models, strict=True)
        )
        log.debug(
            "found %d servos on %s (%s reads)",
            len(self.ids),
            where,
            "fast sync" if self.servos.fast else "sync",
        )

    def hardware_errors(self) -> dict[int, int]:
        """Hardware Error Status (70) of every servo that reports one: {id: bits}."""
        return self.servos.hardware_errors()

    def _check_hardware_errors(self) -> None:
        errors = self.hardware_errors()
        if errors:
            raise BusError(
                "hardware error before start: "
                + "; ".join(self.servos.describe_errors(errors))
                + f"; remove the cause, then power-cycle the servos or run `robodance doctor --port "
                f"{self.bus.port_name} --robot {self.robot.path or self.robot.name} --reboot`"
            )

    def _configure(self) -> None:
        bus = self.bus
        self._acknowledge_writes()
        holding = [i for i, s in zip(self.ids, self.models, strict=True) if bus.read(i, s[Reg.TORQUE_ENABLE])]
        rdt = round(self.robot.bus.return_delay / 2)
        eeprom: list[tuple[int, ModelSpec, list[tuple[Reg, int]]]] = []
        for k, (dxl_id, spec) in enumerate(zip(self.ids, self.models, strict=True)):
            want = [
                (Reg.OPERATING_MODE, POSITION_MODE),
                (Reg.RETURN_DELAY_TIME, rdt),
                (Reg.MIN_POSITION_LIMIT, int(self.min_ticks[k])),
                (Reg.MAX_POSITION_LIMIT, int(self.max_ticks[k])),
            ]
            drive = bus.read(dxl_id, spec[Reg.DRIVE_MODE])
            want.append((Reg.DRIVE_MODE, drive & 0x01))  # keep the reverse bit, velocity-based profile
            changes = [(reg, v) for reg, v in want if bus.read(dxl_id, spec[reg]) != v]
            if changes:
                eeprom.append((dxl_id, spec, changes))
        needs_off = [i for i, _, _ in eeprom if i in holding]
        if needs_off:
            log.warning(
                "servos %s hold torque from an earlier run: turning it off for a moment to write their settings "
                "(support the robot)", format_ids(needs_off),
            )  # fmt: skip
            for dxl_id in needs_off:
                bus.write(dxl_id, self.servos.spec(dxl_id)[Reg.TORQUE_ENABLE], 0)
        for dxl_id, spec, changes in eeprom:
            for reg, value in changes:
                log.debug("servo %d: %s := %d", dxl_id, reg.value, value)
                bus.write(dxl_id, spec[reg], value)
        for dxl_id, spec in zip(self.ids, self.models, strict=True):
            bus.write(dxl_id, spec[Reg.BUS_WATCHDOG], 0)  # clears a trip left by an earlier run

    # --- arm, send, read ----------------------------------------------------------------------

    def _profile(self) -> tuple[dict[int, int], dict[int, int]]:
        vel, acc = {}, {}
        for dxl_id, spec, j in zip(self.ids, self.models, self.robot.joints, strict=True):
            pv, pa = spec[Reg.PROFILE_VELOCITY], spec[Reg.PROFILE_ACCELERATION]
            vel[dxl_id] = max(1, min(int(pv.max or 32767), math.ceil(j.max_speed / pv.scale)))
            acc[dxl_id] = max(1, min(int(pa.max or 32767), math.ceil(j.max_accel / pa.scale)))
        return vel, acc

    def arm(self, hold: F64) -> None:
        """Goal := ``hold`` (verified), then torque on, then the Bus Watchdog."""
        errors = self.hardware_errors()
        if errors:
            raise BusError("hardware error: " + "; ".join(self.servos.describe_errors(errors)))
        ticks = self._goal_ticks(hold)
        self.servos.write_verified(
            Reg.GOAL_POSITION, dict(zip(self.ids, ticks, strict=True)), "set the goal to the present pose"
        )
        vel, acc = self._profile()
        self.servos.write_verified(Reg.PROFILE_ACCELERATION, acc, "set the profile acceleration")
        self.servos.write_verified(Reg.PROFILE_VELOCITY, vel, "set the profile velocity")
        self.servos.write_verified(Reg.TORQUE_ENABLE, dict.fromkeys(self.ids, 1), "turn torque on")
        self._armed = True
        self.was_armed = True
        self._stopped = None
        units = max(1, min(127, round(self.robot.bus.watchdog / 0.02)))
        self.servos.write_verified(Reg.BUS_WATCHDOG, dict.fromkeys(self.ids, units), "arm the Bus Watchdog")
        log.info("torque on; Bus Watchdog %d ms", units * 20)

    def _goal_ticks(self, q: F64, ids: list[int] | None = None) -> list[int]:
        """Goal ticks of servos ``ids`` (default: all) for angles ``q`` (rad, in that order)."""
        # Defence in depth: clamp to the config's limits here too, then to the servo's 48/52.
        k = list(range(len(self.ids))) if ids is None else [self.servos.index(i) for i in ids]
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (len(k),) or not np.all(np.isfinite(q)):
            bad = (
                [self.joint_names[k[n]] for n in np.flatnonzero(~np.isfinite(q))]
                if q.shape == (len(k),)
                else []
            )
            raise BusError(
                f"refusing to send goal {q.tolist()}: not {len(k)} finite angles {bad or ''}".strip()
            )
        q = np.clip(q, self.robot.lower[k], self.robot.upper[k])
        t = np.clip(self.units.to_ticks(q, k), self.min_ticks[k], self.max_ticks[k])
        return [int(v) for v in t]

    def _goal_item(self) -> tuple[int, int]:
        item = self.servos.item(Reg.GOAL_POSITION)
        return item.address, item.size

    def advance(self, dt: float) -> None:
        """Hardware moves in real time; the loop calls this before it waits for the next tick,
        so the slow reads (velocity, current/load, voltage, temperature, Bus Watchdog, at
        ``status_rate``) happen here, in the slack, and the position read after the wait stays
        on time."""
        if self._armed and self._ticks % self.slow_every == 0:
            self._status_read()
        self._ticks += 1

    def _status_read(self) -> None:
        res = self.servos.read(_BLOCK_START, _BLOCK_LEN)
        self._alerted |= {i for i, r in res.items() if r.alert}
        vel = self.servos.decode(Reg.PRESENT_VELOCITY, res, _BLOCK_START)
        self._slow["velocities"] = (
            self.units.direction * np.array(vel) * self.servos.item(Reg.PRESENT_VELOCITY).scale
        )
        cur = []
        for dxl_id, spec in zip(self.ids, self.models, strict=True):
            if Reg.PRESENT_CURRENT in spec:
                it = spec[Reg.PRESENT_CURRENT]
                cur.append(decode(it, res[dxl_id].data, _BLOCK_START) * it.scale)
            else:  # load in % of stall torque -> an estimate of the current
                it = spec[Reg.PRESENT_LOAD]
                cur.append(decode(it, res[dxl_id].data, _BLOCK_START) * it.scale / 100 * spec.stall_current)
        self._slow["currents"] = self.units.direction * np.array(cur)
        self._slow["voltages"] = (
            np.array(self.servos.decode(Reg.PRESENT_INPUT_VOLTAGE, res, _BLOCK_START)) * 0.1
        )
        self._slow["temperatures"] = np.array(self.servos.decode(Reg.PRESENT_TEMPERATURE, res, _BLOCK_START))
        wd = self.servos.read(self.servos.item(Reg.BUS_WATCHDOG).address, 1)
        tripped = [i for i, r in wd.items() if r.data and r.data[0] == 0xFF]
        if tripped:
            raise BusError(
                f"{name_servos(tripped, self.servos.label)} stopped by the Bus Watchdog: the host did not "
                f"talk to {'them' if len(tripped) > 1 else 'it'} for over {self.robot.bus.watchdog:g} s "
                "(the computer stalled, or the bus was interrupted)"
            )

    def read_state(self) -> JointState:
        """Present positions (one group read), with the latest slow values; the Alert bit of any
        servo adds its Hardware Error Status to ``errors``."""
        ticks, res = self._read_present()
        q = self.units.to_rad(ticks)
        self._last_q = q
        errors: tuple[str, ...] = ()
        alerted = self._alerted | {i for i, r in res.items() if r.alert}
        self._alerted = set()
        if alerted:
            errors = tuple(self.servos.describe_errors(self.servos.hardware_errors(sorted(alerted))))
        return self._state(q, errors)

    def _read_present(self) -> tuple[F64, dict[int, ReadResult]]:
        """(J,) Present Position in ticks, and the group read's answers (one read)."""
        item = self.servos.item(Reg.PRESENT_POSITION)
        res = self.servos.read(item.address, item.size)
        return np.array(self.servos.decode(Reg.PRESENT_POSITION, res, item.address)), res

    def present_ticks(self) -> list[int]:
        """(J,) Present Position in ticks, one group read."""
        return [int(v) for v in self._read_present()[0]]

    def _before_torque_off(self, dxl_id: int, spec: ModelSpec) -> None:
        self.bus.write(dxl_id, spec[Reg.BUS_WATCHDOG], 0)

    def present_positions(self) -> F64:
        """(J,) rad, one group read (used by calibration and the hold stop)."""
        return self.units.to_rad(self._read_present()[0])

    # --- stop, close ----------------------------------------------------------------------------

    def stop(self, policy: StopPolicy) -> None:
        """Clear the watchdog, then hold (goal := present, torque stays on) or relax (torque off).
        Every write is verified. Servos that cannot be reached are left to their Bus Watchdog,
        listed in :attr:`unreached` and named in the BusError."""
        self._stopped = policy
        failures: list[str] = []
        unreached: list[int] = []
        wd = self.servos.item(Reg.BUS_WATCHDOG)
        for dxl_id in self.ids:
            try:
                self.bus.write(dxl_id, wd, 0)
            except PortLost as e:  # no servo can be reached through a port that is gone
                failures.append(str(e))
                unreached = list(self.ids)
                break
            except BusError as e:
                failures.append(str(e))
                unreached.append(dxl_id)
                if not self.bus.is_open:
                    unreached = list(self.ids)
                    break
        reach = [i for i in self.ids if i not in unreached]
        if policy == "hold" and reach:
            try:
                item = self.servos.item(Reg.PRESENT_POSITION)
                res = self.bus.sync_read(item.address, item.size, reach)
                here = [i for i in reach if res[i].data is not None]
                if here:
                    ticks = self.servos.decode(Reg.PRESENT_POSITION, res, item.address, here)
                    goal = self._goal_ticks(
                        self.units.to_rad(ticks, [self.servos.index(i) for i in here]), here
                    )
                    self.servos.write_verified(
                        Reg.GOAL_POSITION, dict(zip(here, goal, strict=True)), "hold the present pose"
                    )
                unreached += [i for i in reach if i not in here]
            except BusError as e:
                failures.append(str(e))
        elif reach:
            te = self.servos.item(Reg.TORQUE_ENABLE)
            for dxl_id in reach:
                try:
                    self.bus.write(dxl_id, te, 0)
                except BusError as e:
                    failures.append(str(e))
                    unreached.append(dxl_id)
        self._stop_report(
            policy, failures, unreached, "unreachable servos stop on their own through the Bus Watchdog"
        )
