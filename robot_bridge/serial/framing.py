"""Packets on the wire (PROTOCOL.md, "Framing"): COBS, a 0x00 delimiter, CRC-16/CCITT-FALSE.

A decoded packet is ``version u8 | type u8 | seq u16 | payload | crc u16``, little-endian,
the CRC over everything before it. ``StreamDecoder`` turns a byte stream into packets,
resynchronising at every ``0x00`` and counting what it drops and the ``seq`` gaps it sees.
"""

from __future__ import annotations

import binascii
import enum
import struct
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass

from cobs import cobs

from robot_bridge.errors import FramingError

__all__ = [
    "DELIMITER",
    "HEADER_SIZE",
    "MAX_PACKET_SIZE",
    "PROTOCOL_VERSION",
    "DropReason",
    "Packet",
    "SeqCounter",
    "StreamDecoder",
    "crc16",
    "decode_frame",
    "encode_packet",
]

PROTOCOL_VERSION = 1
DELIMITER = b"\x00"
HEADER_SIZE = 4
CRC_SIZE = 2
MAX_PACKET_SIZE = 1024
"""A decoded packet longer than this is bad (PROTOCOL.md)."""
SEQ_MODULO = 1 << 16

_HEADER = struct.Struct("<BBH")
_CRC = struct.Struct("<H")
# The longest COBS encoding of a MAX_PACKET_SIZE packet; anything longer between two
# delimiters is garbage, and the decoder need not buffer it.
_MAX_ENCODED = MAX_PACKET_SIZE + MAX_PACKET_SIZE // 254 + 2


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, not reflected): ``123456789`` → 0x29B1."""
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True, slots=True)
class Packet:
    """One decoded packet: its ``type``, the sender's ``seq`` and the raw ``payload``."""

    type: int
    seq: int
    payload: bytes = b""

    def __post_init__(self) -> None:
        if not 0 <= self.type <= 0xFF:
            raise ValueError(f"packet type {self.type!r} must fit in one byte (0..255)")
        if not 0 <= self.seq < SEQ_MODULO:
            raise ValueError(f"packet seq {self.seq!r} must fit in u16 (0..65535)")
        if HEADER_SIZE + len(self.payload) + CRC_SIZE > MAX_PACKET_SIZE:
            raise ValueError(
                f"payload of {len(self.payload)} bytes makes the packet longer than "
                f"{MAX_PACKET_SIZE} bytes; split it"
            )


def encode_packet(packet: Packet) -> bytes:
    """The bytes on the wire for ``packet``: COBS of header, payload and CRC, then 0x00."""
    body = _HEADER.pack(PROTOCOL_VERSION, packet.type, packet.seq) + packet.payload
    return cobs.encode(body + _CRC.pack(crc16(body))) + DELIMITER


class DropReason(enum.Enum):
    """Why a received packet was dropped."""

    COBS = "cobs"
    """The bytes between two delimiters are no valid COBS."""
    TOO_SHORT = "too_short"
    """Fewer bytes than a header and a CRC."""
    TOO_LONG = "too_long"
    """Longer than 1024 bytes decoded."""
    CRC = "crc"
    VERSION = "version"
    UNKNOWN_TYPE = "unknown_type"


def decode_frame(frame: bytes, known_types: Iterable[int] | None = None) -> Packet:
    """Decode the COBS bytes between two delimiters (without them) into a packet.

    Raises ``FramingError`` with a ``DropReason``; ``known_types`` (if given) are the types
    this receiver understands, anything else is ``UNKNOWN_TYPE``.
    """
    if len(frame) > _MAX_ENCODED:
        raise FramingError(f"frame of {len(frame)} encoded bytes is too long", DropReason.TOO_LONG)
    try:
        raw = cobs.decode(frame)
    except cobs.DecodeError as exc:
        raise FramingError(f"bad COBS: {exc}", DropReason.COBS) from None
    if len(raw) < HEADER_SIZE + CRC_SIZE:
        raise FramingError(f"packet of {len(raw)} bytes is too short", DropReason.TOO_SHORT)
    if len(raw) > MAX_PACKET_SIZE:
        raise FramingError(f"packet of {len(raw)} bytes is too long", DropReason.TOO_LONG)
    body, (crc,) = raw[:-CRC_SIZE], _CRC.unpack(raw[-CRC_SIZE:])
    if crc16(body) != crc:
        raise FramingError(
            f"CRC 0x{crc:04X} does not match the packet's 0x{crc16(body):04X}", DropReason.CRC
        )
    version, ptype, seq = _HEADER.unpack_from(body)
    if version != PROTOCOL_VERSION:
        raise FramingError(f"protocol version {version}, expected 1", DropReason.VERSION)
    if known_types is not None and ptype not in known_types:
        raise FramingError(f"unknown packet type 0x{ptype:02X}", DropReason.UNKNOWN_TYPE)
    return Packet(ptype, seq, bytes(body[HEADER_SIZE:]))


class SeqCounter:
    """Counts the gaps in a sender's ``seq`` (lost packets), across the wrap at 65535.

    A jump backwards (seq older than the last one, or a sender that restarted) is not a
    loss: it is counted in ``resyncs`` and followed from there.
    """

    def __init__(self) -> None:
        self.last: int | None = None
        self.lost = 0
        self.resyncs = 0

    def see(self, seq: int) -> int:
        """Note one received ``seq``; return how many packets were lost just before it."""
        gap = 0
        if self.last is not None:
            ahead = (seq - self.last) % SEQ_MODULO
            # Half the sequence space forward is a gap; the other half is "behind" us.
            if 0 < ahead < SEQ_MODULO // 2:
                gap = ahead - 1
            else:
                self.resyncs += 1
        self.last = seq
        self.lost += gap
        return gap


class StreamDecoder:
    """Turns a byte stream into packets; resynchronises at 0x00; counts every drop.

    Bytes before the first delimiter seen are treated like any frame: if they do not
    decode, they are dropped and counted. ``known_types`` as in ``decode_frame``.
    """

    def __init__(self, known_types: Iterable[int] | None = None) -> None:
        self.known_types = frozenset(known_types) if known_types is not None else None
        self.dropped: Counter[DropReason] = Counter()
        self.seq = SeqCounter()
        self.received = 0
        self._buffer = bytearray()
        self._overflow = False

    @property
    def lost(self) -> int:
        """Packets lost, judged by gaps in the sender's ``seq``."""
        return self.seq.lost

    def feed(self, data: bytes) -> list[Packet]:
        """Take the next bytes of the stream; return the packets they completed."""
        packets: list[Packet] = []
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                self._append(data[start:])
                return packets
            self._append(data[start:end])
            frame, overflow = bytes(self._buffer), self._overflow
            self._buffer.clear()
            self._overflow = False
            start = end + 1
            if overflow:
                self.dropped[DropReason.TOO_LONG] += 1
                continue
            if not frame:
                continue  # back-to-back delimiters: an idle line, not a packet
            try:
                packet = decode_frame(frame, self.known_types)
            except FramingError as exc:
                self.dropped[exc.reason] += 1  # type: ignore[index]
                continue
            self.received += 1
            self.seq.see(packet.seq)
            packets.append(packet)

    def _append(self, chunk: bytes) -> None:
        if self._overflow:
            return
        self._buffer += chunk
        if len(self._buffer) > _MAX_ENCODED:
            # Garbage without delimiters: drop it now rather than buffer without bound.
            self._buffer.clear()
            self._overflow = True
