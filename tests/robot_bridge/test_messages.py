"""Every message of PROTOCOL.md packs and unpacks, and rejects payloads that do not fit."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robot_bridge.errors import PayloadError
from robot_bridge.serial import messages as m
from robot_bridge.serial.framing import Packet, encode_packet
from robot_bridge.types import Action, MoveResult

u8 = st.integers(0, 255)
u16 = st.integers(0, 65535)
text = st.text(max_size=40)
values = st.lists(u16, max_size=m.MAX_CHUNK_VALUES).map(tuple)


def _chunk(cls: type) -> st.SearchStrategy[m.Message]:
    return st.integers(1, 255).flatmap(
        lambda chunks: st.builds(
            cls,
            scan_id=u16,
            chunk=st.integers(0, chunks - 1),
            chunks=st.just(chunks),
            offset=u16,
            values=values,
        )
    )


any_message = st.one_of(
    st.sampled_from([m.Hello(), m.Heartbeat(), m.Stop(), m.EStop(), m.Reset()]),
    st.builds(m.Move, cmd_id=u16, action=st.sampled_from(list(m.ACTION_CODES))),
    st.builds(m.Scan, scan_id=u16),
    st.builds(
        m.HelloAck,
        protocol=st.just(1),
        fw_major=u8,
        fw_minor=u8,
        ir_count=u8,
        depth_w=u8,
        depth_h=u8,
        thermal_w=u8,
        thermal_h=u8,
        watchdog_ms=u16,
        cell_mm=u16,
    ),
    st.builds(m.Ack, acked_seq=u16, status=st.sampled_from(m.AckStatus)),
    st.builds(m.MoveDone, cmd_id=u16, result=st.sampled_from(MoveResult)),
    st.builds(
        m.Status,
        t_ms=st.integers(0, 2**32 - 1),
        x_mm=st.integers(-(2**31), 2**31 - 1),
        y_mm=st.integers(-(2**31), 2**31 - 1),
        heading_cdeg=st.integers(0, 35999),
        moving=st.booleans(),
        estop=st.booleans(),
        battery_mv=u16,
        ir_mm=st.lists(u16, max_size=8).map(tuple),
    ),
    _chunk(m.DepthChunk),
    _chunk(m.ThermalChunk),
    st.builds(m.Log, code=u8, text=text),
    st.builds(m.Fault, code=st.sampled_from(m.FaultCode), text=text),
)


@given(any_message, u16)
def test_every_message_round_trips_through_a_packet(message: m.Message, seq: int) -> None:
    packet = m.encode(message, seq)
    assert packet.seq == seq
    assert m.decode(packet) == message
    assert len(encode_packet(packet)) <= 1024 + 8


def test_types_match_the_protocol_page() -> None:
    assert {1, 2, 3, 4, 5, 6, 7} == m.HOST_TYPES
    assert {0x81, 0x82, 0x83, 0x90, 0x91, 0x92, 0x9E, 0x9F} == m.ROBOT_TYPES


def test_a_move_payload_is_cmd_id_then_action() -> None:
    assert m.Move(0x1234, Action.ROTATE_RIGHT).pack() == bytes([0x34, 0x12, 4])


@pytest.mark.parametrize(
    ("ptype", "payload"),
    [
        (m.Move.TYPE, bytes([1, 0])),
        (m.Move.TYPE, bytes([1, 0, 1, 0])),
        (m.Move.TYPE, bytes([1, 0, 0])),
        (m.Move.TYPE, bytes([1, 0, 5])),
        (m.Hello.TYPE, b"\x00"),
        (m.Scan.TYPE, b"\x01"),
        (m.Ack.TYPE, bytes([0, 0, 4])),
        (m.MoveDone.TYPE, bytes([0, 0, 6])),
        (m.Status.TYPE, bytes(19)),
        (m.Status.TYPE, bytes(14) + (36000).to_bytes(2, "little") + bytes(2)),
        (m.DepthChunk.TYPE, bytes([0, 0, 2, 2, 0, 0])),
        (m.DepthChunk.TYPE, bytes([0, 0, 0, 1, 0, 0]) + bytes(2 * 385)),
        (m.Fault.TYPE, bytes([9]) + b"x"),
        (m.Log.TYPE, b""),
        (m.HelloAck.TYPE, bytes([2]) + bytes(13)),
        (0x55, b""),
    ],
)
def test_payloads_that_do_not_fit_their_type_are_rejected(ptype: int, payload: bytes) -> None:
    with pytest.raises(PayloadError):
        m.decode(Packet(ptype, 0, payload))


def test_status_carries_as_many_ir_ranges_as_its_length_says() -> None:
    status = m.Status(1, -917, 1834, 27000, True, False, 12100, (300, m.NO_RANGE, 5, 6, 7))
    assert len(status.pack()) == 18 + 2 * 5
    assert m.decode(m.encode(status, 3)) == status
