"""One emulated Dynamixel servo: its control table (from :mod:`robodance.backends.dynamixel.tables`)
with the firmware's rules, and a motion model.

Rules kept (X-series e-Manual):

* Read-only registers and undefined addresses refuse writes (Access Error 7); a write must cover
  whole registers (Data Length Error 5); values outside a register's range give Data Range Error
  4, outside a limit set by another register (Goal Position vs. 48/52) Data Limit Error 6.
* EEPROM (addresses below 64) is locked while Torque Enable is 1 (Access Error 7).
* Indirect Data (224-251, 634-661) reads and writes the address its Indirect Address (168/578)
  holds, with that register's rules.
* Extended Position Control Mode (Operating Mode 4): Goal Position takes multi-turn values within
  ±1,048,575 and ignores Min/Max Position Limit (52/48); CLEAR (Clear Multi-Turn) brings Present
  Position back within one turn, only while the servo is stopped.
* Hardware Error Status (70) latches faults; a status packet then carries the Alert bit (0x80).
  A fault whose bit is set in Shutdown (63) turns torque off, and only REBOOT clears it.
* Bus Watchdog (98): with torque on, if no instruction packet arrives for 98 × 20 ms, the servo
  stops, Profile Velocity/Acceleration become 0, 98 reads -1 and the goal registers refuse
  writes (Data Range Error) until 98 is written 0.

Motion: the goal is followed through the servo's profile (velocity-based: trapezoid limited by
Profile Velocity and Profile Acceleration, 0 meaning unlimited; time-based with Drive Mode bit 2:
the move takes Profile Velocity ms), capped at the model's no-load speed, then a first-order lag
``tau`` for the position loop. Positions are in pulses (ticks) as floats.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Final

from robodance.backends.dynamixel.protocol import ALERT, CommError, HardwareError
from robodance.backends.dynamixel.tables import ItemSpec, ModelSpec, Reg
from robodance.limits import XSERIES_BAUDS

__all__ = ["EXTENDED_GOAL_MAX", "EXTENDED_POSITION_MODE", "GoalWrite", "VirtualServo"]

_GOALS: Final = (Reg.GOAL_PWM, Reg.GOAL_CURRENT, Reg.GOAL_VELOCITY, Reg.GOAL_POSITION)
#: Operating Mode (11) value of Extended Position Control Mode (multi-turn).
EXTENDED_POSITION_MODE: Final = 4
#: Goal Position range in Extended Position Control Mode, pulses (±256 turns of 4096).
EXTENDED_GOAL_MAX: Final = 1_048_575
#: Baud Rate register value -> bit/s (X-series e-Manual, Baud Rate (8)).
BAUD_RATES: Final[dict[int, int]] = dict(enumerate(XSERIES_BAUDS))


@dataclasses.dataclass(frozen=True)
class GoalWrite:
    """A goal position the host tried to write (accepted or not), for tests and audits."""

    t: float
    servo_id: int
    ticks: int
    accepted: bool
    torque_on: bool


class VirtualServo:
    """A servo of model ``spec`` with ID ``dxl_id``, at ``position`` ticks.

    Args:
        spec: Its control table.
        dxl_id: Its ID (written into the table).
        firmware: Firmware version it reports (decides Fast Sync Read support).
        position: Initial shaft position, ticks.
        tau: Position-loop lag, s.
        voltage: Input voltage, V (default: the model's recommended voltage).
        on_goal: Called with every goal-position write attempt (the bus records them).
    """

    def __init__(
        self,
        spec: ModelSpec,
        dxl_id: int,
        *,
        firmware: int | None = None,
        position: float = 2048.0,
        tau: float = 0.03,
        voltage: float | None = None,
        temperature: float = 32.0,
        on_goal: Callable[[GoalWrite], None] | None = None,
    ) -> None:
        self.spec = spec
        self.firmware = spec.emulated_firmware if firmware is None else firmware
        self.tau = tau
        self.voltage = spec.recommended_voltage if voltage is None else voltage
        self.temperature = temperature
        self.on_goal = on_goal
        self.t = bytearray(spec.table_size)
        # Per-address lookup: the register starting at each address, and the one covering each byte.
        self._start: list[ItemSpec | None] = [None] * spec.table_size
        self._cover: list[ItemSpec | None] = [None] * spec.table_size
        self._indirect: list[tuple[int, int]] = []  # (first data address, first address register)
        for item in spec:
            for k in range(item.count):
                sub = dataclasses.replace(item, address=item.address + k * item.size, count=1)
                self._start[sub.address] = sub
                for a in range(sub.address, sub.end):
                    self._cover[a] = sub
            if item.indirect is not None:
                self._indirect.append((spec[item.indirect].address, item.address))
        self._ndata = {spec[it.indirect].address: it.count for it in spec if it.indirect is not None}
        # (address, size, signed) of every register, for the hot paths.
        self._at = {it.reg: (it.address, it.size, it.signed) for it in spec}
        self._stale = False  # present values not yet written into the table since the last move
        self.pos = float(position)
        self.vel = 0.0  # ticks/s of the profile trajectory
        self.traj = float(position)
        self.shutdown_latched = False
        self.last_packet = 0.0  # time of the last instruction packet heard (watchdog)
        self.registered: tuple[int, bytes] | None = None  # REG_WRITE staged (address, data)
        self.overload = False  # fault injection: a latched overload when torque is on
        self._time_based_start: tuple[float, float, float] | None = None  # (t0, from, to)
        self._now = 0.0
        self.factory_reset(0xFF)
        self.poke(Reg.ID, dxl_id)

    # --- raw table access -----------------------------------------------------------------

    def get(self, reg: Reg) -> int:
        """A register's value (signed where the register is)."""
        if self._stale:
            self.refresh_present()
        return self._get(reg)

    def _get(self, reg: Reg) -> int:
        addr, size, signed = self._at[reg]
        return int.from_bytes(self.t[addr : addr + size], "little", signed=signed)

    def get_addr(self, addr: int, size: int) -> int:
        """The unsigned value of ``size`` bytes at ``addr``."""
        return int.from_bytes(self.t[addr : addr + size], "little")

    def poke(self, reg: Reg | int, value: int, size: int | None = None) -> None:
        """Set a register (by name, or by address and size) with no checks, as firmware would."""
        if self._stale:
            self.refresh_present()  # so the motion state cannot overwrite this value later
        if isinstance(reg, Reg):
            it = self.spec[reg]
            addr, size = it.address, it.size
        else:
            addr = reg
            size = size or (self._start[addr].size if self._start[addr] else 1)  # type: ignore[union-attr]
        self.t[addr : addr + size] = (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little")
        if addr == self.spec[Reg.PRESENT_POSITION].address:
            self.pos = self.traj = float(self._get(Reg.PRESENT_POSITION))

    @property
    def id(self) -> int:
        return self.t[self._at[Reg.ID][0]]

    @property
    def baud(self) -> int:
        """Bit/s it listens at (from Baud Rate (8))."""
        return BAUD_RATES.get(self.t[self.spec[Reg.BAUD_RATE].address], 57600)

    @property
    def return_delay(self) -> float:
        """Return Delay Time in s."""
        return self.t[self.spec[Reg.RETURN_DELAY_TIME].address] * 2e-6

    @property
    def status_return_level(self) -> int:
        return self.t[self._at[Reg.STATUS_RETURN_LEVEL][0]]

    @property
    def torque(self) -> bool:
        return self.t[self._at[Reg.TORQUE_ENABLE][0]] == 1

    @property
    def hardware_error(self) -> int:
        return self.t[self._at[Reg.HARDWARE_ERROR_STATUS][0]]

    @property
    def watchdog_tripped(self) -> bool:
        return self.t[self._at[Reg.BUS_WATCHDOG][0]] == 0xFF

    @property
    def supports_fast_sync_read(self) -> bool:
        return self.spec.supports_fast_sync_read(self.firmware)

    def status_error(self, comm: int = 0) -> int:
        """The ERR byte of a status packet: the error number plus Alert when a fault is latched."""
        return comm | (ALERT if self.hardware_error else 0)

    # --- instructions -----------------------------------------------------------------------

    def read(self, addr: int, length: int) -> tuple[int, bytes]:
        """READ: (error number, data). Undefined bytes inside the table read as 0."""
        if length < 1 or addr + length > len(self.t):
            return CommError.ACCESS, b""
        if self._stale:
            self.refresh_present()
        data = bytearray(self.t[addr : addr + length])
        for data_addr, addr_reg in self._indirect:
            n = self._ndata[data_addr]
            lo, hi = max(addr, data_addr), min(addr + length, data_addr + n)
            for a in range(lo, hi):
                target = int.from_bytes(
                    self.t[addr_reg + 2 * (a - data_addr) : addr_reg + 2 * (a - data_addr) + 2], "little"
                )
                data[a - addr] = self.t[target] if target < len(self.t) else 0
        return CommError.NONE, bytes(data)

    def _indirect_target(self, a: int) -> int | None:
        """The address Indirect Data byte ``a`` stands for (its Indirect Address), or None when
        ``a`` is not an Indirect Data byte."""
        for data_addr, addr_reg in self._indirect:
            k = a - data_addr
            if 0 <= k < self._ndata[data_addr]:
                return int.from_bytes(self.t[addr_reg + 2 * k : addr_reg + 2 * k + 2], "little")
        return None

    def _resolve_indirect(self, addr: int, data: bytes) -> list[tuple[int, bytes]]:
        """A WRITE as runs of (address, bytes) on the registers themselves: each Indirect Data
        byte goes to the address in its Indirect Address (e-Manual, Indirect Address 168/578),
        as reads already come from there. A write that touches no Indirect Data is one run."""
        end = addr + len(data)
        if not any(d < end and addr < d + self._ndata[d] for d, _ in self._indirect):
            return [(addr, data)]
        runs: list[tuple[int, bytearray]] = []
        for k, byte in enumerate(data):
            target = self._indirect_target(addr + k)
            a = addr + k if target is None else target
            if runs and runs[-1][0] + len(runs[-1][1]) == a:
                runs[-1][1].append(byte)
            else:
                runs.append((a, bytearray([byte])))
        return [(a, bytes(b)) for a, b in runs]

    def check_write(self, addr: int, data: bytes) -> tuple[int, list[tuple[ItemSpec, int]]]:
        """Validate a WRITE without applying it: (error number, [(register, value), ...]).
        Writes through Indirect Data are checked (and later applied) at their mapped address."""
        if not data or addr + len(data) > len(self.t):
            return CommError.ACCESS, []
        out: list[tuple[ItemSpec, int]] = []
        for a, d in self._resolve_indirect(addr, data):
            if self._indirect_target(a) is not None:
                return CommError.ACCESS, []  # an Indirect Address pointing at Indirect Data
            err = self._check_run(a, d, out)
            if err:
                return err, []
        return CommError.NONE, out

    def _check_run(self, addr: int, data: bytes, out: list[tuple[ItemSpec, int]]) -> int:
        """Check one contiguous run of a WRITE, appending (register, value) to ``out``."""
        end = addr + len(data)
        if end > len(self.t):
            return CommError.ACCESS
        a = addr
        torque = self.torque
        while a < end:
            it = self._start[a]
            if it is None:
                return CommError.DATA_LENGTH if self._cover[a] is not None else CommError.ACCESS
            if it.end > end:
                return CommError.DATA_LENGTH
            if not it.writable or (it.eeprom and torque):
                return CommError.ACCESS
            value = it.decode(int.from_bytes(data[a - addr : it.end - addr], "little"))
            err = self._check_value(it, value, out)
            if err:
                if it.reg is Reg.GOAL_POSITION:
                    self._record_goal(value, False)
                return err
            out.append((it, value))
            a = it.end
        return CommError.NONE

    def _check_value(self, it: ItemSpec, value: int, pending: list[tuple[ItemSpec, int]]) -> int:
        if it.reg in _GOALS and self.watchdog_tripped:
            return CommError.DATA_RANGE
        if it.reg is Reg.BUS_WATCHDOG and value != 0 and self.watchdog_tripped:
            return CommError.DATA_RANGE  # the error must be cleared by writing 0 first
        if it.values and value not in it.values:
            return CommError.DATA_RANGE
        if (it.min is not None and value < it.min) or (it.max is not None and value > it.max):
            return CommError.DATA_RANGE

        def current(reg: Reg) -> int:
            for p, v in pending:  # a limit written in the same packet applies at once
                if p.reg is reg:
                    return v
            return self.get(reg)

        if it.reg is Reg.GOAL_POSITION and current(Reg.OPERATING_MODE) == EXTENDED_POSITION_MODE:
            # Extended Position Control Mode: multi-turn goals, and Min/Max Position Limit
            # (52/48) are not used (e-Manual, Operating Mode (11) and Goal Position (116)).
            return CommError.NONE if abs(value) <= EXTENDED_GOAL_MAX else CommError.DATA_RANGE
        if it.min_item is not None and value < current(it.min_item):
            return CommError.DATA_LIMIT
        if it.max_item is not None and value > current(it.max_item):
            return CommError.DATA_LIMIT
        if it.limit_item is not None and abs(value) > current(it.limit_item):
            return CommError.DATA_LIMIT
        return CommError.NONE

    def write(self, addr: int, data: bytes) -> int:
        """WRITE: validate every register, then apply all or nothing. Returns the error number."""
        err, values = self.check_write(addr, data)
        if err:
            return err
        for it, value in values:
            self._apply(it, value)
        return CommError.NONE

    def _apply(self, it: ItemSpec, value: int) -> None:
        reg = it.reg
        if reg is Reg.TORQUE_ENABLE and value == 1:
            if self.shutdown_latched:
                return  # after a shutdown only REBOOT re-enables torque
            self.last_packet = self._now
            self.traj = self.pos
            self.vel = 0.0
        if reg is Reg.TORQUE_ENABLE and value == 0:
            self.vel = 0.0
        if reg is Reg.GOAL_POSITION:
            self._record_goal(value, True)
            self._time_based_start = (self._now, self.traj, float(value))
        self.t[it.address : it.end] = it.encode(value).to_bytes(it.size, "little")

    def _record_goal(self, ticks: int, accepted: bool) -> None:
        if self.on_goal is not None:
            self.on_goal(GoalWrite(self._now, self.id, ticks, accepted, self.torque))

    def reg_write(self, addr: int, data: bytes) -> int:
        """REG_WRITE: validate now, apply on ACTION."""
        err, _ = self.check_write(addr, data)
        if err:
            return err
        self.registered = (addr, bytes(data))
        self.poke(Reg.REGISTERED_INSTRUCTION, 1)
        return CommError.NONE

    def action(self) -> int:
        """ACTION: apply the REG_WRITE staged (Instruction Error when there is none)."""
        if self.registered is None:
            return CommError.INSTRUCTION
        addr, data = self.registered
        self.registered = None
        self.poke(Reg.REGISTERED_INSTRUCTION, 0)
        return self.write(addr, data)

    def reboot(self) -> None:
        """REBOOT: RAM back to defaults (torque off, errors and watchdog cleared); EEPROM kept."""
        for it in self.spec:
            if not it.eeprom and it.default is not None:
                for k in range(it.count):
                    a = it.address + k * it.size
                    # Indirect Address n defaults to the address of Indirect Data n.
                    val = it.default + k if it.indirect is not None else it.default
                    self.t[a : a + it.size] = it.encode(val).to_bytes(it.size, "little")
        self.shutdown_latched = False
        self.overload = False
        self.registered = None
        self.traj = self.pos
        self.vel = 0.0
        self._set_goal_to_present()
        self.refresh_present()

    def factory_reset(self, option: int) -> None:
        """FACTORY_RESET: 0xFF all, 0x01 all but ID, 0x02 all but ID and baud rate."""
        keep_id, keep_baud = self.t[self._at[Reg.ID][0]], self.t[self.spec[Reg.BAUD_RATE].address]
        for it in self.spec:
            if it.eeprom and it.default is not None:
                self.t[it.address : it.end] = it.encode(it.default).to_bytes(it.size, "little")
        if option in (0x01, 0x02):
            self.poke(Reg.ID, keep_id)
        if option == 0x02:
            self.poke(Reg.BAUD_RATE, keep_baud)
        self.poke(Reg.FIRMWARE_VERSION, self.firmware)
        self.reboot()

    def clear_multi_turn(self) -> None:
        """CLEAR (Clear Multi-Turn): Present Position back within one turn (0 to resolution - 1),
        the angle kept. Goal and trajectory move by the same whole turns, so the horn stays put."""
        if self._stale:
            self.refresh_present()
        res = self.spec.resolution
        shift = math.floor(round(self.pos) / res) * res
        if shift == 0:
            return
        self.pos -= shift
        self.traj -= shift
        if self._time_based_start is not None:
            t0, start, end = self._time_based_start
            self._time_based_start = (t0, start - shift, end - shift)
        it = self.spec[Reg.GOAL_POSITION]
        goal = self._get(Reg.GOAL_POSITION) - shift
        self.t[it.address : it.end] = it.encode(round(goal)).to_bytes(it.size, "little")
        self.refresh_present()

    def heard_packet(self, now: float) -> None:
        """Any instruction packet on the bus feeds the Bus Watchdog."""
        self.last_packet = now

    # --- motion and sensors -----------------------------------------------------------------

    def _set_goal_to_present(self) -> None:
        it = self.spec[Reg.GOAL_POSITION]
        self.t[it.address : it.end] = it.encode(round(self.pos)).to_bytes(4, "little")

    def latch(self, bits: int) -> None:
        """Latch hardware error bits; shut down (torque off) if Shutdown (63) selects one."""
        a = self.spec[Reg.HARDWARE_ERROR_STATUS].address
        self.t[a] |= bits
        if self.t[self.spec[Reg.SHUTDOWN].address] & bits:
            self.shutdown_latched = True
            self.t[self._at[Reg.TORQUE_ENABLE][0]] = 0
            self.vel = 0.0

    def update(self, now: float) -> None:
        """Advance the servo to time ``now`` (s): watchdog, faults, motion, present values."""
        dt = max(0.0, now - self._now)
        self._now = now
        t = self.t
        sp = self.spec
        torque = t[sp[Reg.TORQUE_ENABLE].address] == 1
        # Input voltage outside the EEPROM limits latches the voltage error (e-Manual 32/34).
        vmax = self._get(Reg.MAX_VOLTAGE_LIMIT) * 0.1
        vmin = self._get(Reg.MIN_VOLTAGE_LIMIT) * 0.1
        if not vmin <= self.voltage <= vmax:
            self.latch(HardwareError.INPUT_VOLTAGE)
        if self.overload and torque:
            self.latch(HardwareError.OVERLOAD)
        torque = t[sp[Reg.TORQUE_ENABLE].address] == 1
        wd_addr = sp[Reg.BUS_WATCHDOG].address
        wd = t[wd_addr]
        if torque and 0 < wd <= 127 and now - self.last_packet > wd * 0.02:
            t[wd_addr] = 0xFF
            self.poke(Reg.PROFILE_VELOCITY, 0)
            self.poke(Reg.PROFILE_ACCELERATION, 0)
            self.vel = 0.0
        if dt > 0:
            self._move(dt, torque)
        self._stale = True

    def _move(self, dt: float, torque: bool) -> None:
        if not torque:
            self.vel = 0.0
            self.traj = self.pos
            return
        res = self.spec.resolution
        vmax = self.spec.no_load_speed * res / (2 * math.pi)  # ticks/s
        if self.watchdog_tripped:
            goal = self.traj  # stopped where it was
            self.vel = 0.0
        else:
            goal = float(self._get(Reg.GOAL_POSITION))
        drive = self._get(Reg.DRIVE_MODE)
        pv, pa = self._get(Reg.PROFILE_VELOCITY), self._get(Reg.PROFILE_ACCELERATION)
        if drive & 0x04 and pv > 0 and self._time_based_start is not None:
            t0, start, end = self._time_based_start
            frac = min(1.0, (self._now - t0) / (pv * 1e-3))
            target = start + (end - start) * frac
            step = max(-vmax * dt, min(vmax * dt, target - self.traj))
            self.vel = step / dt
            self.traj += step
        else:
            v_lim = min(vmax, pv * 0.229 / 60.0 * res) if pv > 0 else vmax
            a_lim = pa * 214.577 / 3600.0 * res if pa > 0 else math.inf
            err = goal - self.traj
            # Trapezoid: the fastest speed that can still stop at the goal, within v_lim.
            v_stop = math.sqrt(2 * a_lim * abs(err)) if math.isfinite(a_lim) else math.inf
            v_want = math.copysign(min(v_lim, v_stop, abs(err) / dt), err)
            dv = v_want - self.vel
            if math.isfinite(a_lim):
                dv = max(-a_lim * dt, min(a_lim * dt, dv))
            self.vel += dv
            self.traj += self.vel * dt
        # Position loop: first-order lag behind the trajectory, never faster than no-load speed.
        alpha = 1.0 - math.exp(-dt / self.tau) if self.tau > 0 else 1.0
        step = (self.traj - self.pos) * alpha
        self.pos += max(-vmax * dt, min(vmax * dt, step))

    def refresh_present(self) -> None:
        """Write the motion state (position, velocity, load, ...) into the present registers."""
        self._stale = False
        t, sp = self.t, self.spec
        res = sp.resolution
        pos = round(self.pos)
        a = sp[Reg.PRESENT_POSITION].address
        t[a : a + 4] = (pos & 0xFFFFFFFF).to_bytes(4, "little")
        a = sp[Reg.POSITION_TRAJECTORY].address
        t[a : a + 4] = (round(self.traj) & 0xFFFFFFFF).to_bytes(4, "little")
        vel_units = round(self.vel / res * 60.0 / 0.229)
        for reg in (Reg.PRESENT_VELOCITY, Reg.VELOCITY_TRAJECTORY):
            a = sp[reg].address
            t[a : a + 4] = (vel_units & 0xFFFFFFFF).to_bytes(4, "little")
        # Load/current: proportional to the tracking error, saturating at stall (a rough stand-in).
        err = (self.traj - self.pos) / res * 2 * math.pi  # rad
        frac = max(-1.0, min(1.0, err / 0.05)) if self.torque else 0.0
        if self.overload:
            frac = 1.0
        if Reg.PRESENT_CURRENT in sp:
            it = sp[Reg.PRESENT_CURRENT]
            val = round(frac * sp.stall_current / it.scale)
        else:
            it = sp[Reg.PRESENT_LOAD]
            val = round(frac * 1000)
        t[it.address : it.end] = it.encode(val).to_bytes(2, "little")
        a = sp[Reg.PRESENT_INPUT_VOLTAGE].address
        t[a : a + 2] = round(self.voltage * 10).to_bytes(2, "little")
        t[sp[Reg.PRESENT_TEMPERATURE].address] = max(0, min(255, round(self.temperature)))
        moving = abs(self.vel) / res * 60.0 / 0.229 > self._get(Reg.MOVING_THRESHOLD)
        t[sp[Reg.MOVING].address] = 1 if moving else 0
        a = sp[Reg.REALTIME_TICK].address
        t[a : a + 2] = (int(self._now * 1000) % 32768).to_bytes(2, "little")
