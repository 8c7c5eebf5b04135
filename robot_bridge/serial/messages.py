"""Every message of PROTOCOL.md as a small typed dataclass, with its payload layout.

``pack()`` gives a message's payload bytes, ``unpack(payload)`` reads them back and raises
``PayloadError`` when the length or a field's value does not fit. ``encode`` / ``decode``
go between messages and ``framing.Packet``.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass
from typing import ClassVar, Self, TypeVar

from robot_bridge.errors import PayloadError
from robot_bridge.serial.framing import Packet
from robot_bridge.types import Action, MoveResult

__all__ = [
    "ACTION_CODES",
    "HOST_TYPES",
    "MAX_CHUNK_VALUES",
    "NO_RANGE",
    "RESULT_CODES",
    "ROBOT_TYPES",
    "Ack",
    "AckStatus",
    "DepthChunk",
    "EStop",
    "Fault",
    "FaultCode",
    "Heartbeat",
    "Hello",
    "HelloAck",
    "Log",
    "Message",
    "Move",
    "MoveDone",
    "Reset",
    "Scan",
    "Status",
    "Stop",
    "ThermalChunk",
    "decode",
    "encode",
]

_E = TypeVar("_E", bound=enum.Enum)

MAX_CHUNK_VALUES = 384
"""Values per DEPTH_CHUNK / THERMAL_CHUNK at most."""
NO_RANGE = 0xFFFF
"""An IR value meaning nothing in range."""

ACTION_CODES = {
    Action.FORWARD: 1,
    Action.BACKWARD: 2,
    Action.ROTATE_LEFT: 3,
    Action.ROTATE_RIGHT: 4,
}
"""MOVE ``action`` on the wire; ``Action.STOP`` is the STOP packet, not a MOVE."""
_ACTIONS = {code: action for action, code in ACTION_CODES.items()}

RESULT_CODES = {
    MoveResult.DONE: 0,
    MoveResult.BLOCKED: 1,
    MoveResult.COLLIDED: 2,
    MoveResult.STUCK: 3,
    MoveResult.STOPPED: 4,
    MoveResult.FELL: 5,
}
"""MOVE_DONE ``result`` on the wire."""
_RESULTS = {code: result for result, code in RESULT_CODES.items()}


class AckStatus(enum.IntEnum):
    """ACK ``status``."""

    OK = 0
    BAD_PAYLOAD = 1
    ESTOPPED = 2
    BUSY = 3


class FaultCode(enum.IntEnum):
    """FAULT ``code``."""

    WATCHDOG = 1
    MOTOR = 2
    SENSOR = 3
    LOW_BATTERY = 4


def _fixed(cls: type, payload: bytes, layout: struct.Struct) -> tuple[int, ...]:
    if len(payload) != layout.size:
        raise PayloadError(f"{cls.__name__} payload is {len(payload)} bytes, must be {layout.size}")
    return layout.unpack(payload)


def _enum_field(cls: type, field: str, value: int, table: dict[int, _E]) -> _E:
    try:
        return table[value]
    except KeyError:
        raise PayloadError(
            f"{cls.__name__} {field} {value} is out of range ({min(table)}..{max(table)})"
        ) from None


class _Empty:
    """A message without payload."""

    TYPE: ClassVar[int]

    def pack(self) -> bytes:
        """The payload: nothing."""
        return b""

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Check that the payload is empty."""
        if payload:
            raise PayloadError(f"{cls.__name__} has no payload, got {len(payload)} bytes")
        return cls()


# -- host → robot ----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Hello(_Empty):
    """0x01: the host asks who is there; the robot answers HELLO_ACK."""

    TYPE: ClassVar[int] = 0x01


@dataclass(frozen=True, slots=True)
class Heartbeat(_Empty):
    """0x02: the host is alive (at least every 200 ms); no answer."""

    TYPE: ClassVar[int] = 0x02


@dataclass(frozen=True, slots=True)
class Move:
    """0x03: one move; ACK at once, MOVE_DONE with the same ``cmd_id`` when it ends."""

    TYPE: ClassVar[int] = 0x03
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HB")
    cmd_id: int
    action: Action

    def pack(self) -> bytes:
        """``cmd_id`` u16, ``action`` u8 (1–4)."""
        return self._LAYOUT.pack(self.cmd_id, ACTION_CODES[self.action])

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read ``cmd_id`` and ``action``; an action other than 1–4 is a ``PayloadError``."""
        cmd_id, code = _fixed(cls, payload, cls._LAYOUT)
        return cls(cmd_id, _enum_field(cls, "action", code, _ACTIONS))


@dataclass(frozen=True, slots=True)
class Stop(_Empty):
    """0x04: motors stop now; a move under way ends STOPPED."""

    TYPE: ClassVar[int] = 0x04


@dataclass(frozen=True, slots=True)
class EStop(_Empty):
    """0x05: motors stop now and the e-stop latches until RESET."""

    TYPE: ClassVar[int] = 0x05


@dataclass(frozen=True, slots=True)
class Reset(_Empty):
    """0x06: clears the e-stop latch."""

    TYPE: ClassVar[int] = 0x06


@dataclass(frozen=True, slots=True)
class Scan:
    """0x07: take a depth and a thermal frame and send them as chunks tagged ``scan_id``."""

    TYPE: ClassVar[int] = 0x07
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<H")
    scan_id: int

    def pack(self) -> bytes:
        """``scan_id`` u16."""
        return self._LAYOUT.pack(self.scan_id)

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read ``scan_id``."""
        return cls(*_fixed(cls, payload, cls._LAYOUT))


# -- robot → host ----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class HelloAck:
    """0x81: who the robot is: protocol, firmware, sensor sizes, watchdog and cell size."""

    TYPE: ClassVar[int] = 0x81
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<BBBBBBBBHH")
    protocol: int = 1
    fw_major: int = 1
    fw_minor: int = 0
    ir_count: int = 5
    depth_w: int = 32
    depth_h: int = 24
    thermal_w: int = 32
    thermal_h: int = 24
    watchdog_ms: int = 500
    cell_mm: int = 917

    def pack(self) -> bytes:
        """Ten fields, eight u8 then ``watchdog_ms`` u16 and ``cell_mm`` u16."""
        return self._LAYOUT.pack(
            self.protocol,
            self.fw_major,
            self.fw_minor,
            self.ir_count,
            self.depth_w,
            self.depth_h,
            self.thermal_w,
            self.thermal_h,
            self.watchdog_ms,
            self.cell_mm,
        )

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read the fields; the protocol must be 1."""
        message = cls(*_fixed(cls, payload, cls._LAYOUT))
        if message.protocol != 1:
            raise PayloadError(f"HelloAck protocol {message.protocol}, this host speaks 1")
        return message


@dataclass(frozen=True, slots=True)
class Ack:
    """0x82: the answer to a host packet, naming its ``seq``."""

    TYPE: ClassVar[int] = 0x82
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HB")
    acked_seq: int
    status: AckStatus = AckStatus.OK

    def pack(self) -> bytes:
        """``acked_seq`` u16, ``status`` u8."""
        return self._LAYOUT.pack(self.acked_seq, self.status)

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read ``acked_seq`` and ``status`` (0–3)."""
        seq, status = _fixed(cls, payload, cls._LAYOUT)
        return cls(seq, _enum_field(cls, "status", status, {s.value: s for s in AckStatus}))


@dataclass(frozen=True, slots=True)
class MoveDone:
    """0x83: the move ``cmd_id`` ended with ``result``."""

    TYPE: ClassVar[int] = 0x83
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HB")
    cmd_id: int
    result: MoveResult

    def pack(self) -> bytes:
        """``cmd_id`` u16, ``result`` u8 (0–5)."""
        return self._LAYOUT.pack(self.cmd_id, RESULT_CODES[self.result])

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read ``cmd_id`` and ``result``."""
        cmd_id, code = _fixed(cls, payload, cls._LAYOUT)
        return cls(cmd_id, _enum_field(cls, "result", code, _RESULTS))


@dataclass(frozen=True, slots=True)
class Status:
    """0x90: odometry (start frame), wheels, e-stop, battery and IR ranges, at 10 Hz."""

    TYPE: ClassVar[int] = 0x90
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<IiiHBBH")
    t_ms: int
    x_mm: int
    y_mm: int
    heading_cdeg: int
    moving: bool
    estop: bool
    battery_mv: int
    ir_mm: tuple[int, ...]
    """One u16 per IR sensor, front-left, left, rear, right, front-right; 0xFFFF = none."""

    def pack(self) -> bytes:
        """The fixed fields, then ``ir_mm`` u16 × ``ir_count``."""
        head = self._LAYOUT.pack(
            self.t_ms,
            self.x_mm,
            self.y_mm,
            self.heading_cdeg,
            int(self.moving),
            int(self.estop),
            self.battery_mv,
        )
        return head + struct.pack(f"<{len(self.ir_mm)}H", *self.ir_mm)

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read the fields; the IR count follows from the length."""
        size = cls._LAYOUT.size
        if len(payload) < size or (len(payload) - size) % 2:
            raise PayloadError(
                f"Status payload is {len(payload)} bytes, must be {size} + 2 per IR sensor"
            )
        t_ms, x_mm, y_mm, heading, moving, estop, battery = cls._LAYOUT.unpack_from(payload)
        if heading >= 36000:
            raise PayloadError(f"Status heading_cdeg {heading} is out of range (0..35999)")
        for name, flag in (("moving", moving), ("estop", estop)):
            if flag > 1:
                raise PayloadError(f"Status {name} {flag} is out of range (0..1)")
        count = (len(payload) - size) // 2
        ir = struct.unpack_from(f"<{count}H", payload, size)
        return cls(t_ms, x_mm, y_mm, heading, bool(moving), bool(estop), battery, ir)


@dataclass(frozen=True, slots=True)
class _Chunk:
    """A piece of one scan's image: values ``offset`` … ``offset + len(values) - 1``."""

    TYPE: ClassVar[int]
    _LAYOUT: ClassVar[struct.Struct] = struct.Struct("<HBBH")
    scan_id: int
    chunk: int
    chunks: int
    offset: int
    values: tuple[int, ...]

    def pack(self) -> bytes:
        """``scan_id`` u16, ``chunk`` u8, ``chunks`` u8, ``offset`` u16, then u16 values."""
        head = self._LAYOUT.pack(self.scan_id, self.chunk, self.chunks, self.offset)
        return head + struct.pack(f"<{len(self.values)}H", *self.values)

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read the header and values; at most 384 values, ``chunk`` < ``chunks``."""
        size = cls._LAYOUT.size
        count, odd = divmod(len(payload) - size, 2)
        if len(payload) < size or odd or count > MAX_CHUNK_VALUES:
            raise PayloadError(
                f"{cls.__name__} payload is {len(payload)} bytes, must be {size} + 2 per "
                f"value with at most {MAX_CHUNK_VALUES} values"
            )
        scan_id, chunk, chunks, offset = cls._LAYOUT.unpack_from(payload)
        if chunk >= chunks:
            raise PayloadError(f"{cls.__name__} chunk {chunk} is not below chunks {chunks}")
        values = struct.unpack_from(f"<{count}H", payload, size)
        return cls(scan_id, chunk, chunks, offset, values)


@dataclass(frozen=True, slots=True)
class DepthChunk(_Chunk):
    """0x91: depth in mm, 0 = no return, row-major from the top-left."""

    TYPE: ClassVar[int] = 0x91


@dataclass(frozen=True, slots=True)
class ThermalChunk(_Chunk):
    """0x92: temperature in centikelvin (30815 = 35.0 °C), row-major from the top-left."""

    TYPE: ClassVar[int] = 0x92


@dataclass(frozen=True, slots=True)
class _Text:
    """A byte code followed by UTF-8 text."""

    TYPE: ClassVar[int]
    code: int
    text: str = ""

    def pack(self) -> bytes:
        """The code u8, then the text in UTF-8."""
        return bytes([self.code]) + self.text.encode()

    @classmethod
    def unpack(cls, payload: bytes) -> Self:
        """Read the code and the text (undecodable bytes shown as U+FFFD)."""
        if not payload:
            raise PayloadError(f"{cls.__name__} payload is empty, must hold at least a code")
        return cls._make(payload[0], payload[1:].decode("utf-8", errors="replace"))

    @classmethod
    def _make(cls, code: int, text: str) -> Self:
        return cls(code, text)


@dataclass(frozen=True, slots=True)
class Log(_Text):
    """0x9E: a line of the robot's log; ``code`` is the level (10 debug … 40 error)."""

    TYPE: ClassVar[int] = 0x9E


@dataclass(frozen=True, slots=True)
class Fault(_Text):
    """0x9F: something went wrong on the robot (``code`` a ``FaultCode``)."""

    TYPE: ClassVar[int] = 0x9F

    @classmethod
    def _make(cls, code: int, text: str) -> Self:
        return cls(_enum_field(cls, "code", code, {f.value: f for f in FaultCode}), text)


Message = (
    Hello
    | Heartbeat
    | Move
    | Stop
    | EStop
    | Reset
    | Scan
    | HelloAck
    | Ack
    | MoveDone
    | Status
    | DepthChunk
    | ThermalChunk
    | Log
    | Fault
)
"""Any message of the protocol."""

_HOST = (Hello, Heartbeat, Move, Stop, EStop, Reset, Scan)
_ROBOT = (HelloAck, Ack, MoveDone, Status, DepthChunk, ThermalChunk, Log, Fault)
_BY_TYPE: dict[int, type] = {cls.TYPE: cls for cls in (*_HOST, *_ROBOT)}
HOST_TYPES = frozenset(cls.TYPE for cls in _HOST)
"""Types a robot understands (host → robot)."""
ROBOT_TYPES = frozenset(cls.TYPE for cls in _ROBOT)
"""Types a host understands (robot → host)."""


def encode(message: Message, seq: int) -> Packet:
    """The packet carrying ``message`` as the sender's packet number ``seq``."""
    return Packet(message.TYPE, seq, message.pack())


def decode(packet: Packet) -> Message:
    """The message in ``packet``; ``PayloadError`` if the payload does not fit its type."""
    try:
        cls = _BY_TYPE[packet.type]
    except KeyError:
        raise PayloadError(f"unknown packet type 0x{packet.type:02X}") from None
    message: Message = cls.unpack(packet.payload)  # type: ignore[attr-defined]
    return message
