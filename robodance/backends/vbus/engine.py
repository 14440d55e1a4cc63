"""The servos of one bus and the Protocol 2.0 instructions they answer, without any I/O.

:class:`VirtualBus` takes a parsed instruction packet and returns the status packets the servos
would send, in order, each with the servo that sends it (for its Return Delay Time). The pty
server (:mod:`.server`) adds the wire timing and the faults that need a clock; the golden-packet
tests call :meth:`VirtualBus.handle` directly.

Instructions: PING (unicast and broadcast), READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET,
REBOOT, CLEAR, SYNC_READ, SYNC_WRITE, FAST_SYNC_READ, BULK_READ, BULK_WRITE, FAST_BULK_READ.
Broadcast READ/WRITE get no answer; Status Return Level 0 answers only PING, 1 also READ-type
instructions; a packet with a bad CRC is ignored (a servo cannot trust the ID in it); an unknown
instruction sent to one servo gets Instruction Error.
"""

from __future__ import annotations

import dataclasses
import logging
import random
from collections.abc import Iterable

from robodance.backends.dynamixel.protocol import (
    BROADCAST_ID,
    CommError,
    Inst,
    Packet,
    crc16,
    fast_sync_read_status,
    status_packet,
)
from robodance.backends.dynamixel.tables import Reg
from robodance.backends.vbus.servo import GoalWrite, VirtualServo

__all__ = ["Reply", "TorqueEvent", "VirtualBus"]

log = logging.getLogger(__name__)

_READS = (Inst.READ, Inst.SYNC_READ, Inst.FAST_SYNC_READ, Inst.BULK_READ, Inst.FAST_BULK_READ)


@dataclasses.dataclass(frozen=True)
class Reply:
    """A status packet and the servo that starts sending it."""

    data: bytes
    servo: VirtualServo


@dataclasses.dataclass(frozen=True)
class TorqueEvent:
    """Torque turned on or off on a servo, with its goal and present position then (ticks)."""

    t: float
    servo_id: int
    on: bool
    goal: int
    present: int


def _u16(b: bytes, i: int) -> int:
    return b[i] | (b[i + 1] << 8)


class VirtualBus:
    """Servos by ID, plus the fault state that decides who hears and who answers.

    Attributes:
        servos: Every servo on the bus by its ID (also the silent ones).
        silent: IDs that neither hear nor answer (missing, dropped out).
        host_baud: The host's bit rate, if known: servos at another Baud Rate do not hear it.
        crc_rate, timeout_rate: Fraction of status packets sent with a broken CRC, or not sent.
        goal_writes: Every goal-position write attempt, accepted or refused, in order.
        torque_events: Every change of Torque Enable by an instruction.
        t_armed: Time of the first torque-on (fault times are relative to it), or None.
    """

    def __init__(self, servos: Iterable[VirtualServo] = (), *, seed: int = 0) -> None:
        self.servos: dict[int, VirtualServo] = {}
        self.silent: set[int] = set()
        self.host_baud: int | None = None
        self.crc_rate = 0.0
        self.timeout_rate = 0.0
        self.goal_writes: list[GoalWrite] = []
        self.torque_events: list[TorqueEvent] = []
        self.t_armed: float | None = None
        self.packets = 0
        self._rng = random.Random(seed)
        self._now = 0.0
        self._updated = -1.0
        for s in servos:
            self.add(s)

    def add(self, servo: VirtualServo) -> VirtualServo:
        servo.on_goal = self.goal_writes.append
        self.servos[servo.id] = servo
        return servo

    # --- helpers ------------------------------------------------------------------------------

    def _hears(self, s: VirtualServo) -> bool:
        return s.id not in self.silent and (self.host_baud is None or s.baud == self.host_baud)

    def listening(self, dxl_id: int) -> VirtualServo | None:
        """The servo with this ID if it is on the bus and hears the host."""
        s = self.servos.get(dxl_id)
        return s if s is not None and self._hears(s) else None

    def update(self, now: float) -> None:
        """Advance every servo to ``now`` (s), at most every 0.5 ms (the emulator's resolution)."""
        self._now = now
        if now - self._updated < 0.0005 and now >= self._updated:
            return
        self._updated = now
        for s in self.servos.values():
            s.update(now)

    def _status(self, s: VirtualServo, comm: int, params: bytes = b"") -> Reply:
        return Reply(status_packet(s.id, s.status_error(comm), params), s)

    def _answers(self, s: VirtualServo, inst: int) -> bool:
        """Status Return Level (68): 0 only PING, 1 PING and reads, 2 everything."""
        srl = s.status_return_level
        return inst == Inst.PING or srl >= 2 or (srl == 1 and inst in _READS)

    def _write(self, s: VirtualServo, addr: int, data: bytes) -> int:
        torque_before = s.torque
        err = s.write(addr, data)
        if s.torque != torque_before:
            self.torque_events.append(
                TorqueEvent(self._now, s.id, s.torque, s.get(Reg.GOAL_POSITION), s.get(Reg.PRESENT_POSITION))
            )
            if s.torque and self.t_armed is None:
                self.t_armed = self._now
        if addr <= s.spec[Reg.ID].address < addr + len(data) and s.id not in self.servos:
            self._rekey()
        return err

    def _rekey(self) -> None:
        self.servos = {s.id: s for s in self.servos.values()}

    def _damage(self, replies: list[Reply]) -> list[Reply]:
        """Apply the reply faults: drop some (timeouts), flip some CRCs."""
        out = []
        for r in replies:
            if self.timeout_rate and self._rng.random() < self.timeout_rate:
                continue
            if self.crc_rate and self._rng.random() < self.crc_rate:
                bad = bytearray(r.data)
                bad[-1] ^= 0xA5
                r = Reply(bytes(bad), r.servo)
            out.append(r)
        return out

    # --- dispatch ------------------------------------------------------------------------------

    def handle(self, pkt: Packet) -> list[Reply]:
        """The status packets answering ``pkt``, in the order the servos send them."""
        self.packets += 1
        if not pkt.crc_ok:
            log.debug("ignoring a packet with a bad CRC: %s", pkt.raw.hex(" "))
            return []
        for s in self.servos.values():
            if self._hears(s):
                s.heard_packet(self._now)
        try:
            inst = Inst(pkt.inst)
        except ValueError:
            target = self.listening(pkt.id)
            return [self._status(target, CommError.INSTRUCTION)] if target is not None else []
        handler = _HANDLERS.get(inst)
        if handler is None:
            target = self.listening(pkt.id)
            return [self._status(target, CommError.INSTRUCTION)] if target is not None else []
        return self._damage(handler(self, pkt))

    def _ping(self, pkt: Packet) -> list[Reply]:
        targets = (
            sorted((s for s in self.servos.values() if self._hears(s)), key=lambda s: s.id)
            if pkt.id == BROADCAST_ID
            else [s for s in [self.listening(pkt.id)] if s is not None]
        )
        return [
            self._status(s, 0, bytes((s.spec.number & 0xFF, s.spec.number >> 8, s.firmware))) for s in targets
        ]

    def _unicast(self, pkt: Packet) -> VirtualServo | None:
        return None if pkt.id == BROADCAST_ID else self.listening(pkt.id)

    def _read(self, pkt: Packet) -> list[Reply]:
        s = self._unicast(pkt)
        if s is None or not self._answers(s, Inst.READ):
            return []
        if len(pkt.params) != 4:
            return [self._status(s, CommError.DATA_LENGTH)]
        err, data = s.read(_u16(pkt.params, 0), _u16(pkt.params, 2))
        return [self._status(s, err, data)]

    def _write_inst(self, pkt: Packet) -> list[Reply]:
        targets = self._targets(pkt)
        replies = []
        for s in targets:
            if len(pkt.params) < 3:
                err: int = CommError.DATA_LENGTH
            else:
                err = self._write(s, _u16(pkt.params, 0), pkt.params[2:])
            if pkt.id != BROADCAST_ID and self._answers(s, Inst.WRITE):
                replies.append(self._status(s, err))
        return replies

    def _targets(self, pkt: Packet) -> list[VirtualServo]:
        if pkt.id == BROADCAST_ID:
            return [s for s in self.servos.values() if self._hears(s)]
        s = self.listening(pkt.id)
        return [s] if s is not None else []

    def _reg_write(self, pkt: Packet) -> list[Reply]:
        replies = []
        for s in self._targets(pkt):
            err = (
                s.reg_write(_u16(pkt.params, 0), pkt.params[2:])
                if len(pkt.params) >= 3
                else CommError.DATA_LENGTH
            )
            if pkt.id != BROADCAST_ID and self._answers(s, Inst.REG_WRITE):
                replies.append(self._status(s, err))
        return replies

    def _action(self, pkt: Packet) -> list[Reply]:
        replies = []
        for s in self._targets(pkt):
            torque_before = s.torque
            err = s.action()
            if s.torque != torque_before:
                self.torque_events.append(
                    TorqueEvent(
                        self._now, s.id, s.torque, s.get(Reg.GOAL_POSITION), s.get(Reg.PRESENT_POSITION)
                    )
                )
            if pkt.id != BROADCAST_ID and self._answers(s, Inst.ACTION):
                replies.append(self._status(s, err))
        return replies

    def _factory_reset(self, pkt: Packet) -> list[Reply]:
        option = pkt.params[0] if pkt.params else 0xFF
        if pkt.id == BROADCAST_ID and option == 0xFF:
            return []  # ignored since firmware 42 (e-Manual, Factory Reset)
        replies = []
        for s in self._targets(pkt):
            if pkt.id != BROADCAST_ID and self._answers(s, Inst.FACTORY_RESET):
                replies.append(self._status(s, 0))  # answered before the reset takes effect
            if s.torque:
                continue  # the e-Manual: not while torque is on
            s.factory_reset(option)
        self._rekey()
        return replies

    def _reboot(self, pkt: Packet) -> list[Reply]:
        replies = []
        for s in self._targets(pkt):
            if pkt.id != BROADCAST_ID and self._answers(s, Inst.REBOOT):
                replies.append(self._status(s, 0))
            if s.torque:
                self.torque_events.append(
                    TorqueEvent(self._now, s.id, False, s.get(Reg.GOAL_POSITION), s.get(Reg.PRESENT_POSITION))
                )
            s.reboot()
        return replies

    def _clear(self, pkt: Packet) -> list[Reply]:
        s = self._unicast(pkt)
        if s is None or not self._answers(s, Inst.CLEAR):
            return []
        ok = pkt.params == b"\x01\x44\x58\x4c\x22"
        if ok and abs(s.vel) > 0.5:
            return [self._status(s, CommError.RESULT_FAIL)]  # only while stopped
        if ok:
            s.clear_multi_turn()
        return [self._status(s, 0 if ok else CommError.DATA_RANGE)]

    def _sync_read(self, pkt: Packet) -> list[Reply]:
        if pkt.id != BROADCAST_ID or len(pkt.params) < 5:
            return []
        addr, n = _u16(pkt.params, 0), _u16(pkt.params, 2)
        replies = []
        for dxl_id in pkt.params[4:]:
            s = self.listening(dxl_id)
            if s is None or not self._answers(s, Inst.SYNC_READ):
                continue
            err, data = s.read(addr, n)
            replies.append(self._status(s, err, data))
        return replies

    def _fast_chain(self, parts: list[tuple[VirtualServo | None, int, int]]) -> list[Reply]:
        """One Fast Sync/Bulk Read status packet. A silent or absent (None) servo, or one without
        Fast Sync Read support, breaks the chain: the packet stops where its part should be."""
        segs: list[tuple[int, int, bytes]] = []
        first: VirtualServo | None = None
        broken = False
        for s, addr, n in parts:
            if s is None or not s.supports_fast_sync_read or not self._hears(s):
                broken = True
                break
            first = first or s
            err, data = s.read(addr, n)
            segs.append((s.status_error(err), s.id, data if not err else bytes(n)))
        if first is None:
            return []
        pkt = fast_sync_read_status(segs) if not broken else self._truncated(segs, parts)
        return [Reply(pkt, first)]

    @staticmethod
    def _truncated(
        segs: list[tuple[int, int, bytes]], parts: list[tuple[VirtualServo | None, int, int]]
    ) -> bytes:
        # The first servo announced the full length; the bytes after the gap never come.
        full_len = 1 + sum(n + 4 for _, _, n in parts)
        pkt = bytearray(
            b"\xff\xff\xfd\x00" + bytes((BROADCAST_ID, full_len & 0xFF, full_len >> 8, Inst.STATUS))
        )
        for err, dxl_id, data in segs:
            pkt += bytes((err, dxl_id)) + data
            c = crc16(pkt)
            pkt += bytes((c & 0xFF, c >> 8))
        return bytes(pkt)

    def _fast_sync_read(self, pkt: Packet) -> list[Reply]:
        if pkt.id != BROADCAST_ID or len(pkt.params) < 5:
            return []
        addr, n = _u16(pkt.params, 0), _u16(pkt.params, 2)
        # An ID that is not on the bus at all (None): the ones before it answer, then silence.
        return self._fast_chain([(self.servos.get(dxl_id), addr, n) for dxl_id in pkt.params[4:]])

    def _sync_write(self, pkt: Packet) -> list[Reply]:
        if pkt.id != BROADCAST_ID or len(pkt.params) < 4:
            return []
        addr, n = _u16(pkt.params, 0), _u16(pkt.params, 2)
        body = pkt.params[4:]
        for k in range(0, len(body) - n, n + 1):
            s = self.listening(body[k])
            if s is not None:
                self._write(s, addr, body[k + 1 : k + 1 + n])
        return []

    def _bulk_read(self, pkt: Packet) -> list[Reply]:
        if pkt.id != BROADCAST_ID:
            return []
        replies = []
        p = pkt.params
        for k in range(0, len(p) - 4, 5):
            s = self.listening(p[k])
            if s is None or not self._answers(s, Inst.BULK_READ):
                continue
            err, data = s.read(_u16(p, k + 1), _u16(p, k + 3))
            replies.append(self._status(s, err, data))
        return replies

    def _fast_bulk_read(self, pkt: Packet) -> list[Reply]:
        if pkt.id != BROADCAST_ID:
            return []
        p = pkt.params
        return self._fast_chain(
            [(self.servos.get(p[k]), _u16(p, k + 1), _u16(p, k + 3)) for k in range(0, len(p) - 4, 5)]
        )

    def _bulk_write(self, pkt: Packet) -> list[Reply]:
        if pkt.id != BROADCAST_ID:
            return []
        p = pkt.params
        k = 0
        while k + 5 <= len(p):
            dxl_id, addr, n = p[k], _u16(p, k + 1), _u16(p, k + 3)
            s = self.listening(dxl_id)
            if s is not None:
                self._write(s, addr, p[k + 5 : k + 5 + n])
            k += 5 + n
        return []


_HANDLERS = {
    Inst.PING: VirtualBus._ping,
    Inst.READ: VirtualBus._read,
    Inst.WRITE: VirtualBus._write_inst,
    Inst.REG_WRITE: VirtualBus._reg_write,
    Inst.ACTION: VirtualBus._action,
    Inst.FACTORY_RESET: VirtualBus._factory_reset,
    Inst.REBOOT: VirtualBus._reboot,
    Inst.CLEAR: VirtualBus._clear,
    Inst.SYNC_READ: VirtualBus._sync_read,
    Inst.SYNC_WRITE: VirtualBus._sync_write,
    Inst.FAST_SYNC_READ: VirtualBus._fast_sync_read,
    Inst.BULK_READ: VirtualBus._bulk_read,
    Inst.BULK_WRITE: VirtualBus._bulk_write,
    Inst.FAST_BULK_READ: VirtualBus._fast_bulk_read,
}
