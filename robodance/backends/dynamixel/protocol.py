"""Dynamixel Protocol 2.0 packets: CRC-16, byte stuffing, building and parsing.

Pure Python with no I/O and no SDK: the host side (:mod:`.bus`) uses ``dynamixel_sdk`` for the wire,
and the virtual bus (:mod:`robodance.backends.vbus`) uses this module to be a servo. Both follow
the ROBOTIS e-Manual, Protocol 2.0 (https://emanual.robotis.com/docs/en/dxl/protocol2/):

* Instruction packet: ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params... | CRC_L CRC_H``.
* Status packet: the same with INST = 0x55 and an ERR byte before the params.
* LEN counts INST, (ERR,) params and the CRC: ``len(params) + 3`` (``+ 4`` for status), after
  stuffing.
* CRC-16: polynomial 0x8005, initial value 0, MSB first, no reflection, no final XOR
  (CRC-16/BUYPASS), over every byte from the header to the last param, after stuffing.
* Byte stuffing: inside INST..params, every ``FF FF FD`` gets a ``FD`` appended (``FF FF FD FD``)
  so the header never appears in the body. The Fast Sync Read status packet is *not* stuffed.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final, Generic, TypeVar

__all__ = [
    "ALERT",
    "BROADCAST_ID",
    "HEADER",
    "MAX_ID",
    "CommError",
    "FrameParser",
    "HardwareError",
    "Inst",
    "Packet",
    "PacketParser",
    "crc16",
    "describe_flags",
    "fast_sync_read_status",
    "instruction_packet",
    "parse_fast_sync_read",
    "status_packet",
    "stuff",
    "unstuff",
]

HEADER: Final[bytes] = b"\xff\xff\xfd\x00"
BROADCAST_ID: Final[int] = 0xFE
#: Highest ID a device may have (253 = 0xFD and 255 = 0xFF would collide with the header).
MAX_ID: Final[int] = 252
#: Bit 7 of a status packet's ERR byte: a hardware error is latched; read Hardware Error Status (70).
ALERT: Final[int] = 0x80
#: Bytes before the params: header(4) + ID + LEN_L + LEN_H + INST.
_PRE: Final[int] = 8


class Inst(enum.IntEnum):
    """Instruction codes (e-Manual Protocol 2.0, Instruction table)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    FACTORY_RESET = 0x06
    REBOOT = 0x08
    CLEAR = 0x10
    STATUS = 0x55
    SYNC_READ = 0x82
    SYNC_WRITE = 0x83
    FAST_SYNC_READ = 0x8A
    BULK_READ = 0x92
    BULK_WRITE = 0x93
    FAST_BULK_READ = 0x9A


class CommError(enum.IntEnum):
    """Error numbers in bits 0-6 of a status packet's ERR byte (a number, not flags)."""

    NONE = 0
    RESULT_FAIL = 1
    INSTRUCTION = 2
    CRC = 3
    DATA_RANGE = 4
    DATA_LENGTH = 5
    DATA_LIMIT = 6
    ACCESS = 7

    @property
    def text(self) -> str:
        return _COMM_TEXT[self]


_COMM_TEXT: Final = {
    CommError.NONE: "no error",
    CommError.RESULT_FAIL: "result fail (the instruction could not be processed)",
    CommError.INSTRUCTION: "instruction error (undefined instruction, or ACTION without REG_WRITE)",
    CommError.CRC: "CRC error (the instruction packet was damaged)",
    CommError.DATA_RANGE: "data range error (value outside the register's range)",
    CommError.DATA_LENGTH: "data length error (wrote fewer bytes than the register holds)",
    CommError.DATA_LIMIT: "data limit error (value outside the configured limit)",
    CommError.ACCESS: "access error (read-only or undefined address, or EEPROM written while torque is on)",
}


_Bit = TypeVar("_Bit", bound=int)
_P = TypeVar("_P")


def describe_flags(value: int, names: Mapping[_Bit, str]) -> str:
    """The texts of the bits of ``value`` named in ``names``, in their order, then any other bits
    (``"unknown bits 0x80"``); ``"none"`` for 0."""
    parts = [text for bit, text in names.items() if value & bit]
    unknown = value & ~sum(names)
    if unknown:
        parts.append(f"unknown bits 0x{unknown:02X}")
    return ", ".join(parts) or "none"


class HardwareError(enum.IntFlag):
    """Bits of Hardware Error Status (70) and Shutdown (63), X-series e-Manual."""

    INPUT_VOLTAGE = 0x01
    OVERHEATING = 0x04
    MOTOR_ENCODER = 0x08
    ELECTRICAL_SHOCK = 0x10
    OVERLOAD = 0x20

    @staticmethod
    def describe(value: int) -> str:
        """``"overload, overheating"`` for the set bits; ``"none"`` for 0."""
        names = {
            HardwareError.INPUT_VOLTAGE: "input voltage out of range",
            HardwareError.OVERHEATING: "overheating",
            HardwareError.MOTOR_ENCODER: "motor encoder fault",
            HardwareError.ELECTRICAL_SHOCK: "electrical shock (motor or circuit fault)",
            HardwareError.OVERLOAD: "overload",
        }
        return describe_flags(value, names)


def _make_table() -> tuple[int, ...]:
    table = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x8005) if c & 0x8000 else (c << 1)
        table.append(c & 0xFFFF)
    return tuple(table)


_CRC_TABLE: Final[tuple[int, ...]] = _make_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """CRC-16/BUYPASS of ``data``, continuing from ``crc`` (table-driven, e-Manual "CRC")."""
    t = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ t[((crc >> 8) ^ b) & 0xFF]
    return crc


def stuff(body: bytes) -> bytes:
    """Byte-stuff INST..params: ``FF FF FD`` -> ``FF FF FD FD``."""
    if b"\xff\xff\xfd" not in body:
        return body
    out = bytearray()
    for i, b in enumerate(body):
        out.append(b)
        if b == 0xFD and i >= 2 and body[i - 1] == 0xFF and body[i - 2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(body: bytes) -> bytes:
    """Undo :func:`stuff`: ``FF FF FD FD`` -> ``FF FF FD``."""
    if b"\xff\xff\xfd\xfd" not in body:
        return body
    out = bytearray()
    i = 0
    while i < len(body):
        b = body[i]
        out.append(b)
        stuffed = b == 0xFD and len(out) >= 3 and out[-2] == 0xFF and out[-3] == 0xFF
        if stuffed and i + 1 < len(body) and body[i + 1] == 0xFD:
            i += 1  # drop the stuffing byte
        i += 1
    return bytes(out)


def _frame(dxl_id: int, body: bytes, *, do_stuff: bool = True) -> bytes:
    body = stuff(body) if do_stuff else body
    n = len(body) + 2
    head = HEADER + bytes((dxl_id, n & 0xFF, n >> 8))
    pkt = head + body
    c = crc16(pkt)
    return pkt + bytes((c & 0xFF, c >> 8))


def instruction_packet(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    """A complete instruction packet (stuffed, with LEN and CRC)."""
    return _frame(dxl_id, bytes((inst,)) + params)


def status_packet(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A complete status packet (INST 0x55) from device ``dxl_id``."""
    return _frame(dxl_id, bytes((Inst.STATUS, error)) + params)


def fast_sync_read_status(parts: list[tuple[int, int, bytes]]) -> bytes:
    """The one Fast Sync Read status packet for devices ``[(error, id, data), ...]`` in order.

    Layout (e-Manual, Fast Sync Read): ``FF FF FD 00 FE LEN 55`` then per device
    ``ERR ID data... CRC_L CRC_H``. Each device's CRC is the running CRC of the packet up to and
    including its data, so the last device's CRC is the packet CRC. Not byte-stuffed.
    """
    n = 1 + sum(len(d) + 4 for _, _, d in parts)
    pkt = bytearray(HEADER + bytes((BROADCAST_ID, n & 0xFF, n >> 8, Inst.STATUS)))
    for err, dxl_id, data in parts:
        pkt += bytes((err, dxl_id)) + data
        c = crc16(pkt)
        pkt += bytes((c & 0xFF, c >> 8))
    return bytes(pkt)


def parse_fast_sync_read(params: bytes, data_length: int) -> list[tuple[int, int, bytes]]:
    """Split a Fast Sync Read status packet from its first ERR byte to its end (CRC included) into
    ``[(error, id, data), ...]``; the per-device CRCs are skipped (the packet CRC covers them)."""
    out = []
    step = data_length + 4
    for k in range(0, len(params) - step + 1, step):
        out.append((params[k], params[k + 1], bytes(params[k + 2 : k + 2 + data_length])))
    return out


@dataclass(frozen=True)
class Packet:
    """One received packet.

    Attributes:
        id: Packet ID (0-252, or 0xFE broadcast).
        inst: Instruction code (0x55 for a status packet).
        params: Params after unstuffing (for a status packet, starting with the ERR byte).
        crc_ok: False when the CRC did not match (the packet should be ignored or refused).
        raw: The bytes as received (stuffed).
    """

    id: int
    inst: int
    params: bytes
    crc_ok: bool
    raw: bytes


class FrameParser(Generic[_P]):
    """Incremental framing of a byte stream (both protocols): :meth:`feed` bytes as they arrive,
    get whole packets back.

    Bytes before a header are noise and skipped; a possible partial header at the end of what has
    arrived is kept. What a frame that starts with the header is, a subclass says in
    :meth:`_frame`.
    """

    def __init__(self, header: bytes) -> None:
        self._header = header
        self._buf = bytearray()
        #: Bytes discarded while hunting for a header (noise on the line).
        self.skipped = 0

    def clear(self) -> None:
        self._buf.clear()

    @property
    def pending(self) -> int:
        """Bytes held waiting for the rest of a packet."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[_P]:
        self._buf += data
        buf = self._buf
        out: list[_P] = []
        while True:
            i = buf.find(self._header)
            if i < 0:
                keep = next(
                    (k for k in range(len(self._header) - 1, 0, -1) if buf.endswith(self._header[:k])), 0
                )
                self.skipped += len(buf) - keep
                del buf[: len(buf) - keep]
                return out
            if i:
                self.skipped += i
                del buf[:i]
            step = self._frame(buf)
            if step is None:
                return out
            n, packet = step
            del buf[:n]
            if packet is None:
                self.skipped += n
            else:
                out.append(packet)

    def _frame(self, buf: bytearray) -> tuple[int, _P | None] | None:
        """At a header at ``buf[0]``: None to wait for more bytes, else ``(n, packet)``: the first
        ``n`` bytes are that packet, or noise to skip when it is None."""
        raise NotImplementedError


class PacketParser(FrameParser[Packet]):
    """Protocol 2.0 framing: it looks for ``FF FF FD 00``, reads LEN, waits for the rest, checks
    the CRC and unstuffs. ``max_length`` bounds LEN so a corrupt length cannot make it wait forever
    for megabytes.
    """

    def __init__(self, *, max_length: int = 1024, unstuff_status: bool = True) -> None:
        super().__init__(HEADER)
        self.max_length = max_length
        self.unstuff_status = unstuff_status

    def _frame(self, buf: bytearray) -> tuple[int, Packet | None] | None:
        if len(buf) < 7:
            return None
        n = buf[5] | (buf[6] << 8)
        if n < 3 or n > self.max_length:
            return 1, None
        total = 7 + n
        if len(buf) < total:
            return None
        raw = bytes(buf[:total])
        crc_ok = crc16(raw[:-2]) == (raw[-2] | (raw[-1] << 8))
        inst = raw[7]
        body = raw[_PRE:-2]
        if inst != Inst.STATUS or self.unstuff_status:
            body = unstuff(body)
        return total, Packet(raw[4], inst, body, crc_ok, raw)
