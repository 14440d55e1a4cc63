"""The virtual bus in Protocol 1.0: AX and MX (1.0 firmware) servos with their real control tables.

:class:`VirtualServo1` keeps a Protocol 1.0 servo's rules (e-Manual, AX-12A / MX-28 pages):

* A write outside a register's range, to a read-only or undefined address, or cut short sets
  Range Error (0x08) and changes nothing; a Goal Position outside the CW/CCW Angle Limits sets
  Angle Limit Error (0x02) and is not taken. EEPROM is not locked by torque (Lock (47) = 1 locks
  it: Range Error).
* Faults (overload, overheating, input voltage) are not latched in a register: their bits are in
  the ERR byte of every status packet while they last; a fault whose bit is set in Shutdown (18)
  turns torque off and sets Torque Limit (34) to 0; the fault's bit stays in the status packets
  until Torque Limit is written again (or a power cycle). There is no Bus Watchdog: a servo holds its last goal for
  ever when the host goes quiet.
* Motion: the goal is followed at Moving Speed (0: the motor's no-load speed), then a first-order
  lag ``tau``.

:class:`VirtualBus1` answers PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_WRITE and, on MX
only, BULK_READ (answers in the order asked, each servo after the one before it); a packet with
a bad checksum sent to one servo gets Checksum Error (0x10); an unknown instruction gets
Instruction Error (0x40). :class:`VBus1` serves it on a pty like :class:`robodance.backends.vbus.VBus`.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Iterable
from typing import Any, cast

import numpy as np

from robodance._types import F64
from robodance.backends.dynamixel.protocol1 import (
    BROADCAST_ID,
    Error1,
    Inst1,
    Packet1,
    Packet1Parser,
    parse_bulk_read_params,
    parse_sync_write_params,
    status_packet,
)
from robodance.backends.dynamixel.tables import ItemSpec, ModelSpec, Reg, load_model
from robodance.backends.dynamixel.units import JointUnits
from robodance.backends.vbus.server import ServedBus
from robodance.backends.vbus.servo import GoalWrite
from robodance.robot.config import RobotConfig

__all__ = ["VBus1", "VirtualBus1", "VirtualServo1", "baud_of_register", "register_of_baud"]

log = logging.getLogger(__name__)


def baud_of_register(value: int) -> int:
    """Protocol 1.0 Baud Rate (4) value -> bit/s: 2,000,000 / (value + 1); MX 250-252: 2.25-3 M."""
    return {250: 2_250_000, 251: 2_500_000, 252: 3_000_000}.get(value, round(2_000_000 / (value + 1)))


def register_of_baud(baud: int) -> int:
    """The Baud Rate (4) value nearest ``baud`` (1 Mbps -> 1, 57600 -> 34)."""
    return max(0, min(249, round(2_000_000 / baud) - 1))


@dataclasses.dataclass(frozen=True)
class Reply1:
    data: bytes
    servo: VirtualServo1


class VirtualServo1:
    """One Protocol 1.0 servo of model ``spec`` (see the module doc)."""

    def __init__(
        self,
        spec: ModelSpec,
        dxl_id: int,
        *,
        position: float = 512.0,
        tau: float = 0.03,
        voltage: float | None = None,
    ) -> None:
        if spec.protocol != 1:
            raise ValueError(f"{spec.name} is a Protocol 2.0 model")
        self.spec = spec
        self.tau = tau
        self.voltage = spec.recommended_voltage if voltage is None else voltage
        self.temperature = 32.0
        self.t = bytearray(spec.table_size)
        self._start: dict[int, ItemSpec] = {it.address: it for it in spec}
        self._cover: dict[int, ItemSpec] = {a: it for it in spec for a in range(it.address, it.end)}
        self.pos = float(position)
        self.overload = False  # fault injection: the load exceeds the torque limit while torque is on
        self.registered: tuple[int, bytes] | None = None
        self.last_t = 0.0
        self.reset()
        self.poke(Reg.ID, dxl_id)

    def reset(self) -> None:
        """Factory values (RESET): every register with a default gets it."""
        for it in self.spec:
            if it.default is not None:
                self.poke(it.reg, it.default)
        self.poke(Reg.FIRMWARE_VERSION, self.spec.emulated_firmware)
        self._present()

    @property
    def id(self) -> int:
        return self.get(Reg.ID)

    @property
    def torque(self) -> bool:
        return bool(self.get(Reg.TORQUE_ENABLE))

    @property
    def return_delay(self) -> float:
        return 2e-6 * self.get(Reg.RETURN_DELAY_TIME)

    @property
    def baud(self) -> int:
        return baud_of_register(self.get(Reg.BAUD_RATE))

    def get(self, reg: Reg) -> int:
        it = self.spec[reg]
        return it.decode(int.from_bytes(self.t[it.address : it.end], "little"))

    def poke(self, reg: Reg, value: int) -> None:
        it = self.spec[reg]
        self.t[it.address : it.end] = it.encode(int(value)).to_bytes(it.size, "little")

    # --- faults and motion -----------------------------------------------------------------

    def fault_bits(self) -> int:
        bits = 0
        lo, hi = self.get(Reg.MIN_VOLTAGE_LIMIT) * 0.1, self.get(Reg.MAX_VOLTAGE_LIMIT) * 0.1
        if not lo <= self.voltage <= hi:
            bits |= Error1.INPUT_VOLTAGE
        if self.temperature > self.get(Reg.TEMPERATURE_LIMIT):
            bits |= Error1.OVERHEATING
        if self.overload and self.torque:
            bits |= Error1.OVERLOAD
        return bits | self.shutdown_bits

    def update(self, now: float) -> None:
        dt = max(0.0, now - self.last_t)
        self.last_t = now
        faults = self.fault_bits()
        if faults & self.get(Reg.SHUTDOWN) and self.torque:
            log.warning("vbus: servo %d shuts down (%s)", self.id, Error1.describe(faults))
            self.poke(Reg.TORQUE_ENABLE, 0)
            self.poke(Reg.TORQUE_LIMIT, 0)
            self.shutdown_bits = faults
        if self.torque and dt > 0:
            goal = float(self.get(Reg.GOAL_POSITION))
            ms = self.spec[Reg.MOVING_SPEED]
            speed = self.get(Reg.MOVING_SPEED) * ms.scale or self.spec.no_load_speed
            vmax = min(speed, self.spec.no_load_speed) * self.spec.resolution / (2 * math.pi)  # ticks/s
            target = self.pos + max(-vmax * dt, min(vmax * dt, goal - self.pos))
            self.pos = target + (self.pos - target) * math.exp(-dt / self.tau) if self.tau > 0 else target
            self._vel = (target - self.pos) / self.tau if self.tau > 0 else 0.0
        self._present()

    #: The faults that shut the servo down: still reported until Torque Limit is written again.
    shutdown_bits = 0
    _vel = 0.0

    def _present(self) -> None:
        self.poke(Reg.PRESENT_POSITION, max(0, min(self.spec.position_max, round(self.pos))))
        sp = self.spec[Reg.PRESENT_SPEED]
        rad_s = self._vel * 2 * math.pi / self.spec.resolution
        self.poke(Reg.PRESENT_SPEED, max(-1023, min(1023, round(rad_s / sp.scale))))
        self.poke(Reg.PRESENT_VOLTAGE, round(self.voltage * 10))
        self.poke(Reg.PRESENT_TEMPERATURE, round(self.temperature))
        moving = self.torque and abs(self.get(Reg.GOAL_POSITION) - self.pos) > 1
        self.poke(Reg.MOVING, int(moving))

    # --- instructions --------------------------------------------------------------------------

    def read(self, address: int, size: int) -> tuple[int, bytes]:
        """(error bits, data) of a READ."""
        if size < 1 or address + size > len(self.t):
            return Error1.RANGE, b""
        return 0, bytes(self.t[address : address + size])

    def write(self, address: int, data: bytes, now: float = 0.0) -> int:
        """Apply a WRITE; the error bits of the answer (0: done)."""
        end = address + len(data)
        k = address
        items: list[tuple[ItemSpec, int]] = []
        while k < end:
            it = self._start.get(k)
            if it is None or it.end > end or not it.writable:
                return Error1.RANGE
            raw = int.from_bytes(data[k - address : it.end - address], "little")
            items.append((it, it.decode(raw)))
            k = it.end
        for it, v in items:
            if it.eeprom and self.get(Reg.LOCK):
                return Error1.RANGE
            if (it.min is not None and v < it.min) or (it.max is not None and v > it.max):
                return Error1.RANGE
            if it.reg == Reg.GOAL_POSITION:
                lo, hi = self.get(Reg.CW_ANGLE_LIMIT), self.get(Reg.CCW_ANGLE_LIMIT)
                if not (lo == hi == 0) and not lo <= v <= hi:
                    self.goal_writes.append(GoalWrite(now, self.id, v, False, self.torque))
                    return Error1.ANGLE_LIMIT
        for it, v in items:
            if it.reg == Reg.TORQUE_ENABLE and v and self.get(Reg.TORQUE_LIMIT) == 0:
                log.debug("servo %d: torque on with Torque Limit 0 (after a shutdown): no force", self.id)
            self.poke(it.reg, v)
            if it.reg == Reg.TORQUE_LIMIT and v > 0:
                self.shutdown_bits = 0
                self.overload = False
            if it.reg == Reg.GOAL_POSITION:
                self.goal_writes.append(GoalWrite(now, self.id, v, True, self.torque))
        return 0

    goal_writes: list[GoalWrite]


class VirtualBus1:
    """Protocol 1.0 servos by ID and the fault state (the attributes :class:`VBusServer` uses)."""

    def __init__(self, servos: Iterable[VirtualServo1] = ()) -> None:
        self.servos: dict[int, VirtualServo1] = {}
        self.silent: set[int] = set()
        self.host_baud: int | None = None
        self.crc_rate = 0.0
        self.timeout_rate = 0.0
        self.t_armed: float | None = None
        self.goal_writes: list[GoalWrite] = []
        self._now = 0.0
        for s in servos:
            self.add(s)

    def add(self, servo: VirtualServo1) -> None:
        servo.goal_writes = self.goal_writes
        self.servos[servo.id] = servo

    def update(self, now: float) -> None:
        self._now = now
        for s in self.servos.values():
            s.update(now)
        if self.t_armed is None and any(s.torque for s in self.servos.values()):
            self.t_armed = now

    def _hears(self, s: VirtualServo1) -> bool:
        if s.id in self.silent:
            return False
        return self.host_baud is None or abs(s.baud - self.host_baud) <= 0.03 * self.host_baud

    def _status(self, s: VirtualServo1, error: int, params: bytes = b"") -> Reply1:
        return Reply1(status_packet(s.id, error | s.fault_bits(), params), s)

    def handle(self, pkt: Any) -> list[Reply1]:
        """The status packets ``pkt`` (a :class:`Packet1`) gets, in order."""
        p = cast(Packet1, pkt)
        inst, params = p.code, p.params
        if p.id == BROADCAST_ID:
            targets = [s for s in self.servos.values() if self._hears(s)]
        else:
            s0 = self.servos.get(p.id)
            targets = [s0] if s0 is not None and self._hears(s0) else []
        if not p.ok:
            return [self._status(s, Error1.CHECKSUM) for s in targets if p.id != BROADCAST_ID]
        out: list[Reply1] = []
        if inst == Inst1.SYNC_WRITE and p.id == BROADCAST_ID:
            parsed = parse_sync_write_params(params)
            if parsed is not None:
                address, _, values = parsed
                for s in targets:
                    if s.id in values:
                        s.write(address, values[s.id], self._now)
            return []
        if inst == Inst1.BULK_READ and p.id == BROADCAST_ID:
            reads = parse_bulk_read_params(params) or []
            for dxl_id, address, size in reads:
                one = self.servos.get(dxl_id)
                if one is None or not self._hears(one) or not one.spec.bulk_read:
                    break  # the servos after a silent one wait for it for ever: nobody else answers
                err, data = one.read(address, size)
                out.append(self._status(one, err, data))
            return out
        for s in targets:
            level = s.get(Reg.STATUS_RETURN_LEVEL)
            answer = p.id != BROADCAST_ID and (
                inst == Inst1.PING or level == 2 or (level == 1 and inst == Inst1.READ)
            )
            err, data = 0, b""
            if inst == Inst1.PING:
                pass
            elif inst == Inst1.READ and len(params) == 2:
                err, data = s.read(params[0], params[1])
            elif inst == Inst1.WRITE and len(params) >= 2:
                err = s.write(params[0], params[1:], self._now)
            elif inst == Inst1.REG_WRITE and len(params) >= 2:
                s.registered = (params[0], params[1:])
                s.poke(Reg.REGISTERED_INSTRUCTION, 1)
            elif inst == Inst1.ACTION:
                if s.registered is None:
                    err = Error1.INSTRUCTION
                else:
                    err = s.write(s.registered[0], s.registered[1], self._now)
                    s.registered = None
                    s.poke(Reg.REGISTERED_INSTRUCTION, 0)
            elif inst == Inst1.RESET:
                dxl_id = s.id
                s.reset()
                s.poke(Reg.ID, 1)
                log.info("vbus: servo %d reset to factory values (ID 1)", dxl_id)
            else:
                err = Error1.INSTRUCTION
            if answer:
                out.append(self._status(s, err, data))
        return out


def servos1_for_robot(
    robot: RobotConfig, *, pose: F64 | None = None, baud: int | None = None, tau: float = 0.03
) -> list[VirtualServo1]:
    """Factory-fresh Protocol 1.0 servos with the config's IDs and models at ``pose`` (rad)."""
    units = JointUnits.for_robot(robot)
    q = robot.home if pose is None else np.asarray(pose, dtype=np.float64)
    out = []
    for j, t in zip(robot.joints, units.to_ticks(q), strict=True):
        s = VirtualServo1(load_model(j.servo_model), j.servo_id, position=float(t), tau=tau)
        s.poke(Reg.BAUD_RATE, register_of_baud(baud or robot.bus.baud))
        out.append(s)
    return out


class VBus1(ServedBus):
    """A Protocol 1.0 virtual bus for ``robot`` on a pty (the same faults and timing as
    :class:`robodance.backends.vbus.VBus`, served by :class:`VBusServer` with a 1.0 parser)."""

    bus: VirtualBus1

    def _make_bus(self, robot: RobotConfig, pose: F64 | None, baud: int, tau: float) -> VirtualBus1:
        return VirtualBus1(servos1_for_robot(robot, pose=pose, baud=baud, tau=tau))

    def _parser(self) -> Packet1Parser:
        return Packet1Parser()

    def servo(self, dxl_id: int) -> VirtualServo1:
        return self.bus.servos[dxl_id]

    @property
    def goal_writes(self) -> list[GoalWrite]:
        return self.bus.goal_writes

    def torques(self) -> dict[int, bool]:
        return {i: s.torque for i, s in self.bus.servos.items()}
