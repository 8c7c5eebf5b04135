"""The wire framing: COBS + CRC-16 packets, the stream decoder, drop and loss counters."""

from __future__ import annotations

import itertools

import pytest
from cobs import cobs
from hypothesis import given, settings
from hypothesis import strategies as st

from robot_bridge.errors import FramingError
from robot_bridge.serial.framing import (
    DropReason,
    Packet,
    SeqCounter,
    StreamDecoder,
    crc16,
    decode_frame,
    encode_packet,
)

packets = st.builds(
    Packet,
    type=st.integers(0, 255),
    seq=st.integers(0, 65535),
    payload=st.binary(max_size=1018),
)
small_packets = st.builds(
    Packet, type=st.integers(0, 255), seq=st.integers(0, 65535), payload=st.binary(max_size=12)
)


def test_crc_matches_the_check_value_of_the_protocol_page() -> None:
    assert crc16(b"123456789") == 0x29B1


def test_a_move_packet_is_eleven_bytes_on_the_wire() -> None:
    wire = encode_packet(Packet(0x03, 0, bytes([1, 0, 1])))
    assert len(wire) == 11
    assert wire.endswith(b"\x00") and wire.count(0) == 1


@given(packets)
def test_any_packet_round_trips(packet: Packet) -> None:
    wire = encode_packet(packet)
    assert wire.count(0) == 1 and wire[-1] == 0
    assert StreamDecoder().feed(wire) == [packet]


def _flipped(wire: bytes, bits: tuple[int, ...]) -> bytes:
    data = bytearray(wire)
    for bit in bits:
        data[bit // 8] ^= 1 << (bit % 8)
    return bytes(data)


@settings(max_examples=40, deadline=None)
@given(small_packets)
def test_every_one_and_two_bit_flip_is_rejected(packet: Packet) -> None:
    wire = encode_packet(packet)
    nbits = len(wire) * 8
    flips = itertools.chain(((b,) for b in range(nbits)), itertools.combinations(range(nbits), 2))
    for bits in flips:
        decoder = StreamDecoder()
        # A flip may turn the delimiter into data: a second, clean delimiter ends the frame.
        assert decoder.feed(_flipped(wire, bits) + b"\x00") == [], bits
        assert sum(decoder.dropped.values()) >= 1


@given(st.binary(max_size=2000), packets)
def test_after_arbitrary_garbage_the_next_valid_packet_decodes(
    garbage: bytes, packet: Packet
) -> None:
    decoder = StreamDecoder()
    # The garbage is whatever the line held before us; the delimiter a sender puts after
    # it resynchronises, and nothing in the garbage may hide the packet that follows.
    decoded = decoder.feed(garbage + b"\x00" + encode_packet(packet))
    assert decoded[-1] == packet


@given(st.binary(max_size=300), st.integers(1, 7))
def test_garbage_fed_in_pieces_decodes_the_same(garbage: bytes, pieces: int) -> None:
    wire = garbage + b"\x00" + encode_packet(Packet(0x90, 5, b"abc"))
    whole = StreamDecoder().feed(wire)
    split = StreamDecoder()
    step = max(1, len(wire) // pieces)
    got = [p for i in range(0, len(wire), step) for p in split.feed(wire[i : i + step])]
    assert got == whole


@pytest.mark.parametrize(
    ("seqs", "lost"),
    [
        ([0, 1, 2, 3], 0),
        ([0, 2, 5], 3),
        ([65534, 65535, 0, 1], 0),
        ([65533, 1], 3),
        ([10, 10, 11], 0),
    ],
)
def test_seq_gaps_are_counted_as_lost_packets_across_the_wrap(seqs: list[int], lost: int) -> None:
    decoder = StreamDecoder()
    for seq in seqs:
        decoder.feed(encode_packet(Packet(0x02, seq)))
    assert decoder.lost == lost
    assert decoder.received == len(seqs)


@given(st.integers(0, 65535), st.lists(st.integers(0, 100), max_size=30))
def test_lost_packets_equal_the_gaps_left_by_any_sender(start: int, skips: list[int]) -> None:
    counter = SeqCounter()
    seq = start
    counter.see(seq)
    for skip in skips:
        seq = (seq + 1 + skip) % 65536
        counter.see(seq)
    assert counter.lost == sum(skips)


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (b"\x05\x01", DropReason.COBS),
        (b"\x03\x01\x02", DropReason.TOO_SHORT),
        (encode_packet(Packet(1, 0))[:-1][:-1] + b"\x55", DropReason.CRC),
    ],
)
def test_bad_frames_name_their_reason(frame: bytes, reason: DropReason) -> None:
    with pytest.raises(FramingError) as caught:
        decode_frame(frame)
    assert caught.value.reason is reason


def test_wrong_version_and_unknown_type_are_dropped_and_counted() -> None:
    body = bytes([2, 0x01, 0, 0])
    bad_version = body + crc16(body).to_bytes(2, "little")
    decoder = StreamDecoder(known_types={0x01})
    assert decoder.feed(cobs.encode(bad_version) + b"\x00") == []
    assert decoder.feed(encode_packet(Packet(0x33, 1))) == []
    assert decoder.dropped == {DropReason.VERSION: 1, DropReason.UNKNOWN_TYPE: 1}


def test_an_endless_frame_is_dropped_without_buffering_it_all() -> None:
    decoder = StreamDecoder()
    for _ in range(100):
        decoder.feed(b"\x01" * 1000)
    assert len(decoder._buffer) <= 1100
    assert decoder.feed(b"\x00" + encode_packet(Packet(1, 0))) == [Packet(1, 0)]
    assert decoder.dropped[DropReason.TOO_LONG] == 1
