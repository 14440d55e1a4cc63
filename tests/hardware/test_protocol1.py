"""Protocol 1.0 codec against the e-Manual's example packets, and parser properties."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robodance.backends.dynamixel.protocol1 import (
    Error1,
    Inst1,
    Packet1Parser,
    bulk_read_params,
    checksum,
    instruction_packet,
    parse_bulk_read_params,
    parse_sync_write_params,
    status_packet,
    sync_write_params,
)

H = bytes.fromhex

# (name, packet, id, INST or ERR, params): copied from the ROBOTIS e-Manual, Protocol 1.0
# (https://emanual.robotis.com/docs/en/dxl/protocol1/, the examples of each instruction).
EMANUAL = [
    ("ping id 1", "FF FF 01 02 01 FB", 1, Inst1.PING, ""),
    ("ping status", "FF FF 01 02 00 FC", 1, 0, ""),
    ("read temperature of id 1", "FF FF 01 04 02 2B 01 CC", 1, Inst1.READ, "2B 01"),
    ("read status: 32 degC", "FF FF 01 03 00 20 DB", 1, 0, "20"),
    ("write id := 1 (broadcast)", "FF FF FE 04 03 03 01 F6", 0xFE, Inst1.WRITE, "03 01"),
    (
        "sync write position and speed of 4 servos",
        "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12",
        0xFE,
        Inst1.SYNC_WRITE,
        "1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03",
    ),
    (
        "bulk read (MX)",
        "FF FF FE 09 92 00 02 01 1E 02 02 24 1D",
        0xFE,
        Inst1.BULK_READ,
        "00 02 01 1E 02 02 24",
    ),
]


@pytest.mark.parametrize(("name", "packet", "dxl_id", "code", "params"), EMANUAL, ids=[e[0] for e in EMANUAL])
def test_emanual_examples_build_and_parse(
    name: str, packet: str, dxl_id: int, code: int, params: str
) -> None:
    raw = H(packet)
    build = status_packet if "status" in name else instruction_packet
    assert build(dxl_id, code, H(params)) == raw
    (pkt,) = Packet1Parser().feed(raw)
    assert pkt.ok and (pkt.id, pkt.code, pkt.params, pkt.raw) == (dxl_id, code, H(params), raw)


def test_sync_write_and_bulk_read_params_round_trip() -> None:
    p = H(EMANUAL[5][4])
    address, size, values = parse_sync_write_params(p)  # type: ignore[misc]
    assert (address, size) == (0x1E, 4)
    assert values == {0: H("10 00 50 01"), 1: H("20 02 60 03"), 2: H("30 00 70 01"), 3: H("20 02 80 03")}
    assert sync_write_params(address, size, values) == p
    reads = parse_bulk_read_params(H(EMANUAL[6][4]))
    assert reads == [(1, 0x1E, 2), (2, 0x24, 2)]
    assert bulk_read_params(reads) == H(EMANUAL[6][4])
    assert parse_sync_write_params(H("1E 04 00 10 00")) is None  # a servo's data cut short
    assert parse_bulk_read_params(H("00 02 01")) is None


def test_error_bits_are_flags() -> None:
    # One status packet can carry several conditions at once (overheating and overload here).
    raw = status_packet(1, Error1.OVERHEATING | Error1.OVERLOAD)
    assert raw == H("FF FF 01 02 24 D8")
    (pkt,) = Packet1Parser().feed(raw)
    assert Error1.describe(pkt.code) == "overheating, overload (the load exceeds the torque limit)"
    assert Error1.describe(0) == "none"


def test_parser_resynchronises_and_flags_bad_checksums() -> None:
    ping = H("FF FF 01 02 01 FB")
    bad = H("FF FF 01 02 01 FA")
    parser = Packet1Parser()
    got = parser.feed(H("00 13 FF") + ping[:3])
    assert got == []
    got = parser.feed(ping[3:] + bad + H("FF FF FF") + ping)
    assert [p.ok for p in got] == [True, False, True]
    assert parser.skipped >= 3


@given(
    st.integers(0, 0xFE),
    st.integers(0, 0xFF),
    st.binary(max_size=60),
    st.binary(max_size=8),
    st.integers(1, 7),
)
def test_any_packet_survives_noise_and_any_split(
    dxl_id: int, code: int, params: bytes, noise: bytes, cut: int
) -> None:
    raw = instruction_packet(dxl_id, code, params)
    assert checksum(raw[2:-1]) == raw[-1]
    stream = noise.replace(b"\xff", b"\x00") + raw
    parser = Packet1Parser()
    got = parser.feed(stream[:cut]) + parser.feed(stream[cut:])
    assert [(p.id, p.code, p.params, p.ok) for p in got] == [(dxl_id, code, params, True)]
