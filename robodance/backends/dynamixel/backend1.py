"""``Dynamixel1Backend``: the play loop's backend on Protocol 1.0 servos (AX-12A/AX-18A, MX-28/64/106
in 1.0 firmware), through ``dynamixel_sdk.PacketHandler(1.0)``.

The same safety as the 2.0 backend (:mod:`.backend`), in the same order, with what 1.0 servos have:

1. ``connect``: ping every configured ID and check its Model Number (a missing servo, or one that
   answers as another model, stops everything); refuse to start while a servo reports a fault
   (Input Voltage, Overheating, Overload bits of its status packets); with torque off set Return
   Delay Time, the CW/CCW Angle Limits (6/8, from the config's joint limits through the
   calibration: the servo itself refuses a goal outside them), Shutdown and Alarm LED to at least
   overheating | overload, and Torque Limit (34) to the joint's ``max_torque`` as a share of the
   stall torque. Nothing moves.
2. ``arm``: goal := the present (clamped) pose, read back; Moving Speed (32) := the joint's
   ``max_speed`` (the servo refuses to move faster whatever it is sent); *then* torque on.
3. ``send``: every goal clamped to the config's limits and to the angle limits in ticks, one
   SYNC_WRITE a tick (Goal Position, 2 bytes).
4. ``read_state``: positions every tick, by one BULK_READ where every servo is MX, else one READ
   per servo; slow values (speed, load, voltage, temperature) at ``status_rate`` in the slack
   (``advance``). A fault bit in any status packet stops the dance.
5. ``stop``/``close``: hold (goal := present, torque on) or relax (torque off), each write
   acknowledged, with retries.

**No Bus Watchdog.** A 1.0 servo keeps its last goal for ever when the host goes quiet (crash,
freeze, unplugged cable). What bounds the harm instead: that last goal was clamped and rate
limited (a pose inside the joint limits, reached at most at Moving Speed), the servo cannot push
harder than Torque Limit, and Shutdown turns torque off on overload or overheating (a blocked or
stalled joint). :meth:`connect` logs a warning saying so; the docs (hardware.md, Protocol 1.0)
tell the user to keep a hand on the power switch.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from robodance._types import F64
from robodance.backends.base import JointState
from robodance.backends.dynamixel.backend_base import ServoBackend
from robodance.backends.dynamixel.bus1 import DxlBus1
from robodance.backends.dynamixel.protocol1 import Error1
from robodance.backends.dynamixel.tables import Reg
from robodance.errors import BusError, ConfigError
from robodance.robot.config import RobotConfig, StopPolicy

__all__ = ["SHUTDOWN_BITS", "Dynamixel1Backend"]

log = logging.getLogger(__name__)

#: Shutdown (18) and Alarm LED (17) always include these: a blocked or overheating servo lets go.
SHUTDOWN_BITS = int(Error1.OVERHEATING | Error1.OVERLOAD)
#: Present Position (36) .. Present Temperature (43): the slow block.
_BLOCK_START, _BLOCK_LEN = 36, 8
_POS = 36


def _format_ids(ids: list[int]) -> str:
    return ", ".join(str(i) for i in sorted(ids))


class Dynamixel1Backend(ServoBackend):
    """Protocol 1.0 servos of ``robot`` on serial port ``port``. See the module doc.

    Args:
        robot: The robot config (``protocol = 1``).
        port: Serial device, or a pty from ``robodance vbus --protocol 1``.
        baud: Bit rate (default: the config's).
        retries: Tries per bus operation.
        status_rate: Hz of the slow reads.
    """

    PROTOCOL = 1.0
    BUS = DxlBus1
    bus: DxlBus1

    def _wrong_protocol(self, robot: RobotConfig) -> str:
        return f"{robot.path}: the robot speaks Protocol {robot.bus.protocol:g}, not 1.0"

    def _check_config(self) -> None:
        robot = self.robot
        two = sorted({m.name for m in self.models if m.protocol != 1})
        if two:
            raise ConfigError(
                f"{robot.path}: protocol = 1, but {', '.join(two)} {'are' if len(two) > 1 else 'is a'} Protocol 2.0 "
                "model(s); a bus speaks one protocol"
            )
        self._check_tick_limits([m.position_max for m in self.models], "the {model}'s 0-{top}", "")
        self.bulk = all(m.bulk_read for m in self.models)

    # --- connect ------------------------------------------------------------------------------

    def connect(self) -> None:
        self.open_checked()
        try:
            self._check_faults("before start")
            self._configure()
        except BaseException:
            self.bus.close()
            raise
        self.bus.low_latency()
        log.warning(
            "Protocol 1.0 servos have no Bus Watchdog: if this computer stalls they hold the last pose "
            "(torque limited to the joints' max_torque, speed to max_speed); keep the servo power switch at hand"
        )

    def _check_servos(self) -> None:
        missing, wrong = self._ping_models()
        problems = []
        where = self.bus.where()
        if missing and len(missing) == len(self.ids):
            problems.append(
                f"no servo answered on {where} in Protocol 1.0 (expected IDs {_format_ids(self.ids)}): check the "
                f"power and the cable, or find the servos with `robodance scan --port {self.bus.port_name} --all-bauds`"
            )
        elif missing:
            problems.append(
                f"{', '.join(self.label(i) for i in missing)} did not answer on {where}: check cable, power, ID and baud"
            )
        problems += wrong
        if problems:
            raise BusError("; ".join(problems))

    def _check_faults(self, when: str) -> None:
        for dxl_id in self.ids:
            self.bus.read_raw(dxl_id, _POS, 2)  # any status packet carries the fault bits
        if self.bus.faults:
            raise BusError(
                f"hardware error {when}: "
                + "; ".join(
                    f"{self.label(i)}: {Error1.describe(v)}" for i, v in sorted(self.bus.faults.items())
                )
                + "; remove the cause, then power-cycle the servos"
            )

    def _configure(self) -> None:
        bus = self.bus
        self._acknowledge_writes()
        rdt = round(self.robot.bus.return_delay / 2)
        for k, (dxl_id, spec, _j) in enumerate(zip(self.ids, self.models, self.robot.joints, strict=True)):
            if bus.read(dxl_id, spec[Reg.TORQUE_ENABLE]):
                log.warning("servo %d holds torque from an earlier run: turning it off to set it up", dxl_id)
                bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 0)
            want = [
                (Reg.RETURN_DELAY_TIME, rdt),
                (Reg.CW_ANGLE_LIMIT, int(self.min_ticks[k])),
                (Reg.CCW_ANGLE_LIMIT, int(self.max_ticks[k])),
                (Reg.SHUTDOWN, bus.read(dxl_id, spec[Reg.SHUTDOWN]) | SHUTDOWN_BITS),
                (Reg.ALARM_LED, bus.read(dxl_id, spec[Reg.ALARM_LED]) | SHUTDOWN_BITS),
            ]
            for reg, value in want:
                if bus.read(dxl_id, spec[reg]) != value:
                    log.debug("servo %d: %s := %d", dxl_id, reg.value, value)
                    bus.write(dxl_id, spec[reg], value)
            bus.write(dxl_id, spec[Reg.TORQUE_LIMIT], self.torque_limit(k))

    def torque_limit(self, k: int) -> int:
        """Torque Limit (34) of joint ``k``: its ``max_torque`` as a share of the stall torque, in
        1023ths (at least 1, at most 1023)."""
        j, m = self.robot.joints[k], self.models[k]
        return max(1, min(1023, math.floor(1023 * j.max_torque / m.stall_torque)))

    def moving_speed(self, k: int) -> int:
        """Moving Speed (32) of joint ``k``: its ``max_speed`` in the model's unit (1-1023; never
        0, which would mean "as fast as the motor goes")."""
        it = self.models[k][Reg.MOVING_SPEED]
        return max(1, min(1023, math.floor(self.robot.joints[k].max_speed / it.scale)))

    # --- arm, send, read ------------------------------------------------------------------------

    def _goal_ticks(self, q: F64) -> list[int]:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (len(self.ids),) or not np.all(np.isfinite(q)):
            raise BusError(f"refusing to send goal {q.tolist()}: not {len(self.ids)} finite angles")
        q = np.clip(q, self.robot.lower, self.robot.upper)
        return [int(v) for v in np.clip(self.units.to_ticks(q), self.min_ticks, self.max_ticks)]

    def arm(self, hold: F64) -> None:
        """Goal := ``hold`` (read back), Moving Speed, Torque Limit, then torque on."""
        self._check_faults("at arm")
        ticks = self._goal_ticks(hold)
        for k, (dxl_id, spec) in enumerate(zip(self.ids, self.models, strict=True)):
            self.bus.write(dxl_id, spec[Reg.GOAL_POSITION], ticks[k])
            back = self.bus.read(dxl_id, spec[Reg.GOAL_POSITION])
            if back != ticks[k]:
                raise BusError(
                    f"{self.label(dxl_id)}: goal reads back {back}, not {ticks[k]}: refusing torque"
                )
            self.bus.write(dxl_id, spec[Reg.MOVING_SPEED], self.moving_speed(k))
            self.bus.write(dxl_id, spec[Reg.TORQUE_LIMIT], self.torque_limit(k))
        for dxl_id, spec in zip(self.ids, self.models, strict=True):
            self.bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 1)
        self._armed = True
        self.was_armed = True
        self._stopped = None
        log.info("torque on (Protocol 1.0: no Bus Watchdog)")

    def _goal_item(self) -> tuple[int, int]:
        item = self.models[0][Reg.GOAL_POSITION]
        return item.address, item.size

    def _read_block(self, address: int, size: int) -> dict[int, bytes]:
        """``size`` bytes at ``address`` of every servo: one BULK_READ (MX), else a READ each."""
        out: dict[int, bytes] = {}
        if self.bulk:
            for _ in range(self.bus.retries):
                got = self.bus.bulk_read([(i, address, size) for i in self.ids if i not in out])
                out.update({i: d for i, d in got.items() if d is not None})
                if len(out) == len(self.ids):
                    break
            silent = [i for i in self.ids if i not in out]
            if silent:
                raise BusError(
                    f"{', '.join(self.label(i) for i in silent)} went silent on {self.bus.where()} "
                    f"(no answer to BULK_READ after {self.bus.retries} tries): check cable and power"
                )
            return out
        return {i: self.bus.read_raw(i, address, size) for i in self.ids}

    def _faults(self) -> tuple[str, ...]:
        return tuple(
            f"{self.label(i)}: {Error1.describe(v)}"
            for i, v in sorted(self.bus.faults.items())
            if i in self.ids
        )

    def read_state(self) -> JointState:
        data = self._read_block(_POS, 2)
        ticks = np.array([int.from_bytes(data[i], "little") for i in self.ids], dtype=np.float64)
        return self._state(self.units.to_rad(ticks), self._faults())

    def advance(self, dt: float) -> None:
        if self._armed and self._ticks % self.slow_every == 0:
            data = self._read_block(_BLOCK_START, _BLOCK_LEN)
            vel, cur, volt, temp = [], [], [], []
            for dxl_id, spec in zip(self.ids, self.models, strict=True):
                d = data[dxl_id]
                sp, ld = spec[Reg.PRESENT_SPEED], spec[Reg.PRESENT_LOAD]
                vel.append(sp.decode(int.from_bytes(d[2:4], "little")) * sp.scale)
                cur.append(ld.decode(int.from_bytes(d[4:6], "little")) * ld.scale / 100 * spec.stall_current)
                volt.append(d[6] * 0.1)
                temp.append(float(d[7]))
            # Protocol 1.0 speed and load are positive CCW; the joint's direction maps them.
            self._slow = {
                "velocities": self.units.direction * np.array(vel),
                "currents": self.units.direction * np.array(cur),
                "voltages": np.array(volt),
                "temperatures": np.array(temp),
            }
        self._ticks += 1

    def present_ticks(self) -> list[int]:
        """(J,) Present Position in ticks (a Bulk Read on MX, a read each on AX)."""
        data = self._read_block(_POS, 2)
        return [int.from_bytes(data[i], "little") for i in self.ids]

    def present_positions(self) -> F64:
        return self.units.to_rad(np.array(self.present_ticks(), dtype=np.float64))

    # --- stop, close ----------------------------------------------------------------------------

    def stop(self, policy: StopPolicy) -> None:
        """Hold (goal := present, torque on) or relax (torque off); every write acknowledged."""
        self._stopped = policy
        failures: list[str] = []
        unreached: list[int] = []
        for k, (dxl_id, spec) in enumerate(zip(self.ids, self.models, strict=True)):
            try:
                if policy == "hold":
                    here = self.bus.read(dxl_id, spec[Reg.PRESENT_POSITION])
                    goal = int(np.clip(here, self.min_ticks[k], self.max_ticks[k]))
                    self.bus.write(dxl_id, spec[Reg.GOAL_POSITION], goal)
                else:
                    self.bus.write(dxl_id, spec[Reg.TORQUE_ENABLE], 0)
            except BusError as e:
                failures.append(str(e))
                unreached.append(dxl_id)
                if "lost the serial port" in str(e):
                    unreached = list(self.ids)
                    break
        self._stop_report(
            policy, failures, unreached, "Protocol 1.0 servos have no watchdog: switch the servo power off"
        )
