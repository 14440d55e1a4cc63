"""Both protocols' parsers share one framing loop (:class:`FrameParser`): properties of it that
hold for either protocol, on any byte stream cut anywhere."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from robodance.backends.dynamixel import protocol as p2
from robodance.backends.dynamixel import protocol1 as p1
from robodance.backends.dynamixel.protocol import FrameParser, Packet
from robodance.backends.dynamixel.protocol1 import Packet1

_PARSERS = {"2.0": p2.PacketParser, "1.0": p1.Packet1Parser}
_PACKET = {
    "2.0": lambda i, b: p2.instruction_packet(i, p2.Inst.WRITE, b),
    "1.0": lambda i, b: p1.instruction_packet(i, p1.Inst1.WRITE, b),
}


def _raw(pkt: Packet | Packet1) -> bytes:
    return pkt.raw


def _feed(parser: FrameParser[Packet] | FrameParser[Packet1], stream: bytes, cuts: list[int]) -> list[bytes]:
    out: list[bytes] = []
    i = 0
    for c in cuts:
        out += [_raw(q) for q in parser.feed(stream[i : i + c])]
        i += c
    out += [_raw(q) for q in parser.feed(stream[i:])]
    return out


@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from(sorted(_PARSERS)),
    st.lists(st.tuples(st.binary(max_size=12), st.integers(0, 200), st.binary(max_size=20)), max_size=5),
    st.binary(max_size=6),
    st.lists(st.integers(1, 9), max_size=40),
)
def test_every_byte_is_a_packet_noise_or_pending(
    protocol: str, parts: list[tuple[bytes, int, bytes]], tail: bytes, cuts: list[int]
) -> None:
    stream = b"".join(noise + _PACKET[protocol](i, body) for noise, i, body in parts) + tail
    parser = _PARSERS[protocol]()
    got = _feed(parser, stream, cuts)
    # Conservation: nothing is lost or counted twice, however the stream was cut.
    assert parser.skipped + sum(map(len, got)) + parser.pending == len(stream)
    # The same packets as when it all arrives at once.
    whole = _PARSERS[protocol]()
    assert got == [_raw(q) for q in whole.feed(stream)]
    assert (whole.skipped, whole.pending) == (parser.skipped, parser.pending)
    parser.clear()
    assert parser.pending == 0


@given(st.sampled_from(sorted(_PARSERS)), st.integers(0, 200), st.binary(max_size=20))
def test_a_packet_after_noise_ending_in_part_of_a_header_is_found(
    protocol: str, dxl_id: int, body: bytes
) -> None:
    pkt = _PACKET[protocol](dxl_id, body)
    parser = _PARSERS[protocol]()
    header = p2.HEADER if protocol == "2.0" else p1.HEADER
    assert parser.feed(b"\x00\x13" + header[:-1]) == []
    assert parser.pending == len(header) - 1  # the partial header is kept, not skipped
    assert [_raw(q) for q in parser.feed(header[-1:] + pkt[len(header) :])] == [header + pkt[len(header) :]]
