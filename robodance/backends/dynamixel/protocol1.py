"""Dynamixel Protocol 1.0 packets: checksum, building and parsing (AX, RX, EX, MX in 1.0 firmware).

Pure Python, no I/O, no SDK (the host talks through ``dynamixel_sdk.PacketHandler(1.0)``; the
virtual bus, :mod:`robodance.backends.vbus.protocol1`, uses this module to be a servo). After the
ROBOTIS e-Manual, Protocol 1.0 (https://emanual.robotis.com/docs/en/dxl/protocol1/):

* Instruction packet: ``FF FF | ID | LEN | INST | params... | CHKSUM``.
* Status packet: ``FF FF | ID | LEN | ERR | params... | CHKSUM``.
* LEN = number of params + 2. CHKSUM = ~(ID + LEN + INST/ERR + params) & 0xFF.
* No byte stuffing, no CRC: a damaged packet is caught only by the 8-bit checksum.
* ERR is a set of flags (:class:`Error1`), not a number as in 2.0: one status packet can say both
  "overheating" and "overload". There is no Alert bit and no Hardware Error Status register: the
  error bits themselves are repeated in every status packet while the condition lasts.
* Instructions: PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_WRITE (0x83) on all models,
  BULK_READ (0x92) on MX only; there is no SYNC_READ, no REBOOT and no Bus Watchdog.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Final

from robodance.backends.dynamixel.protocol import FrameParser, describe_flags

__all__ = [
    "BROADCAST_ID",
    "Error1",
    "Inst1",
    "Packet1",
    "Packet1Parser",
    "bulk_read_params",
    "checksum",
    "instruction_packet",
    "parse_bulk_read_params",
    "parse_sync_write_params",
    "status_packet",
    "sync_write_params",
]

HEADER: Final[bytes] = b"\xff\xff"
BROADCAST_ID: Final[int] = 0xFE
MAX_ID: Final[int] = 253


class Inst1(enum.IntEnum):
    """Instruction codes (e-Manual Protocol 1.0)."""

    PING = 0x01
    READ = 0x02
    WRITE = 0x03
    REG_WRITE = 0x04
    ACTION = 0x05
    RESET = 0x06
    SYNC_WRITE = 0x83
    BULK_READ = 0x92


class Error1(enum.IntFlag):
    """Bits of a Protocol 1.0 status packet's ERR byte (and of Alarm LED (17) / Shutdown (18))."""

    INPUT_VOLTAGE = 0x01
    ANGLE_LIMIT = 0x02
    OVERHEATING = 0x04
    RANGE = 0x08
    CHECKSUM = 0x10
    OVERLOAD = 0x20
    INSTRUCTION = 0x40

    @staticmethod
    def describe(value: int) -> str:
        """``"overheating, overload"`` for the set bits; ``"none"`` for 0."""
        names = {
            Error1.INPUT_VOLTAGE: "input voltage out of range",
            Error1.ANGLE_LIMIT: "goal position outside the angle limits",
            Error1.OVERHEATING: "overheating",
            Error1.RANGE: "value out of range",
            Error1.CHECKSUM: "checksum error (the instruction packet was damaged)",
            Error1.OVERLOAD: "overload (the load exceeds the torque limit)",
            Error1.INSTRUCTION: "instruction error (undefined instruction, or ACTION without REG_WRITE)",
        }
        return describe_flags(value, names)


#: The error bits that are faults of the servo itself (as opposed to a refused instruction).
HARDWARE_BITS: Final[int] = Error1.INPUT_VOLTAGE | Error1.OVERHEATING | Error1.OVERLOAD


def checksum(body: bytes | bytearray) -> int:
    """~(sum of ID .. last param) & 0xFF."""
    return (~sum(body)) & 0xFF


def _frame(dxl_id: int, first: int, params: bytes) -> bytes:
    if not 0 <= dxl_id <= 0xFE:
        raise ValueError(f"ID {dxl_id} outside 0-254")
    n = len(params) + 2
    if n > 0xFF:
        raise ValueError(f"{len(params)} params do not fit one Protocol 1.0 packet (at most 253)")
    body = bytes((dxl_id, n, first)) + params
    return HEADER + body + bytes((checksum(body),))


def instruction_packet(dxl_id: int, inst: int, params: bytes = b"") -> bytes:
    """A complete instruction packet."""
    return _frame(dxl_id, inst, params)


def status_packet(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A complete status packet from servo ``dxl_id`` with ERR flags ``error``."""
    return _frame(dxl_id, error, params)


def sync_write_params(address: int, size: int, values: Mapping[int, bytes]) -> bytes:
    """SYNC_WRITE params: start address, data length, then ``ID data...`` per servo."""
    out = bytearray((address, size))
    for dxl_id, data in values.items():
        if len(data) != size:
            raise ValueError(f"servo {dxl_id}: {len(data)} bytes, expected {size}")
        out += bytes((dxl_id,)) + data
    return bytes(out)


def parse_sync_write_params(params: bytes) -> tuple[int, int, dict[int, bytes]] | None:
    """(address, size, {id: data}) of SYNC_WRITE params, or None when the length does not fit."""
    if len(params) < 2:
        return None
    address, size = params[0], params[1]
    step = size + 1
    body = params[2:]
    if size == 0 or len(body) % step:
        return None
    return address, size, {body[k]: bytes(body[k + 1 : k + step]) for k in range(0, len(body), step)}


def bulk_read_params(reads: Sequence[tuple[int, int, int]]) -> bytes:
    """BULK_READ params (MX): ``0x00`` then ``LEN ID ADDR`` per ``(id, address, size)``."""
    out = bytearray((0x00,))
    for dxl_id, address, size in reads:
        out += bytes((size, dxl_id, address))
    return bytes(out)


def parse_bulk_read_params(params: bytes) -> list[tuple[int, int, int]] | None:
    """``[(id, address, size), ...]`` of BULK_READ params, or None when malformed."""
    if len(params) < 1 or (len(params) - 1) % 3:
        return None
    body = params[1:]
    return [(body[k + 1], body[k + 2], body[k]) for k in range(0, len(body), 3)]


@dataclass(frozen=True)
class Packet1:
    """One received Protocol 1.0 packet.

    Attributes:
        id: Packet ID (0-253, or 0xFE broadcast).
        code: INST of an instruction packet, ERR of a status packet (the wire cannot tell them
            apart: the reader knows which way the packet travelled).
        params: The bytes between INST/ERR and the checksum.
        ok: The checksum matched.
        raw: The bytes as received.
    """

    id: int
    code: int
    params: bytes
    ok: bool
    raw: bytes


class Packet1Parser(FrameParser[Packet1]):
    """Protocol 1.0 framing: it looks for ``FF FF`` followed by an ID other than 0xFF (a third FF
    is taken as noise before the header), reads LEN (at least 2), waits for the rest and checks the
    checksum.
    """

    def __init__(self) -> None:
        super().__init__(HEADER)

    def _frame(self, buf: bytearray) -> tuple[int, Packet1 | None] | None:
        if len(buf) < 4:
            return None
        if buf[2] == 0xFF:  # FF FF FF: the first FF is noise
            return 1, None
        n = buf[3]
        if n < 2:
            return 1, None
        total = 4 + n
        if len(buf) < total:
            return None
        raw = bytes(buf[:total])
        ok = checksum(raw[2:-1]) == raw[-1]
        if not ok and raw[2:-1].find(HEADER) >= 0:
            # A damaged packet with a header inside: resynchronise on that one.
            return 2, None
        return total, Packet1(raw[2], raw[4], raw[5:-1], ok, raw)
