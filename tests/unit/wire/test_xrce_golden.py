"""Every golden datagram PX4 sent or accepted decodes to the fields it meant and re-encodes to the same bytes
(except the padding bytes, which PX4 does not zero: their offsets are listed and checked to be padding)."""

from __future__ import annotations

import struct

import pytest

from tests.harness import xrce_golden as g
from tiltlink.wire.xrce import decode_message, decode_payload, encode_datagram
from tiltlink.wire.xrce.data_payloads import AckNack, Data, Heartbeat, ReadData, WriteData
from tiltlink.wire.xrce.entity_binary import EndpointBinary, GroupBinary, ServiceBinary, TopicBinary
from tiltlink.wire.xrce.entity_payloads import Create, RepresentationFormat, participant_name_from_xml
from tiltlink.wire.xrce.message import STREAM_BEST_EFFORT, STREAM_NONE, STREAM_RELIABLE, SubmessageId
from tiltlink.wire.xrce.objects import AGENT_OBJECT, ObjectId, ObjectKind
from tiltlink.wire.xrce.session_payloads import (
    CreateClient,
    GetInfo,
    Info,
    Status,
    StatusAgent,
    Time,
    Timestamp,
    TimestampReply,
)

# name -> (datagram, PX4 pads it to 4 at the end, offsets of non-zero padding bytes)
GOLDEN: dict[str, tuple[bytes, bool, tuple[int, ...]]] = {
    name: (getattr(g, name), pad_end, garbage)
    for name, pad_end, garbage in (
        ("PING_OUT_OF_SESSION", False, ()),
        ("PONG_OUT_OF_SESSION", False, ()),
        ("CREATE_CLIENT", False, ()),
        ("STATUS_AGENT", False, ()),
        ("CREATE_PARTICIPANT", True, ()),
        ("STATUS_PARTICIPANT", False, ()),
        ("ACKNACK_FIRST", False, ()),
        ("TIMESTAMP", False, ()),
        ("TIMESTAMP_REPLY", False, ()),
        ("CREATE_READER_TRIPLE", True, ()),
        ("READ_DATA_AND_READER_TRIPLE", True, ()),
        ("READ_DATA_AND_WRITER_TRIPLE", True, (151, 183)),
        ("CREATE_REPLIER", True, (15,)),
        ("WRITE_ODOMETRY", True, (126, 127)),
        ("WRITE_STATUS", True, (93, 94, 95)),
        ("WRITE_ATTITUDE", True, ()),
        ("WRITE_COMMAND_ACK", True, (37, 38, 39)),
        ("PING_IN_SESSION", False, ()),
        ("PONG_IN_SESSION", False, ()),
        ("DATA_OFFBOARD_MODE", False, ()),
        ("DATA_MOTORS", False, ()),
        ("DATA_COMMAND_176", False, ()),
        ("DATA_COMMAND_400", False, ()),
        ("DATA_THRUST", False, ()),
        ("DATA_TORQUE", False, ()),
        ("DATA_SERVICE_REQUEST", False, ()),
        ("WRITE_SERVICE_REPLY", True, (61, 62, 63)),
        ("HEARTBEAT_AGENT", False, ()),
        ("ACKNACK_NACK_PX4", False, ()),
        ("STATUS_RETRANSMISSION", False, ()),
        ("HEARTBEAT_PX4", False, ()),
        ("ACKNACK_NACK_AGENT", False, ()),
    )
}


def payloads(datagram: bytes) -> list:
    return [decode_payload(s) for s in decode_message(datagram).submessages]


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_golden_reencodes_to_the_same_bytes_except_padding(name: str) -> None:
    datagram, pad_end, garbage = GOLDEN[name]
    msg = decode_message(datagram)
    again = encode_datagram(msg.header, [decode_payload(s) for s in msg.submessages], pad_end=pad_end)
    assert len(again) == len(datagram)
    differ = tuple(i for i in range(len(datagram)) if again[i] != datagram[i])
    assert differ == garbage
    assert all(again[i] == 0 for i in garbage)  # where they differ, ours is zero padding


def test_every_submessage_kind_the_agent_meets_is_in_the_golden_set() -> None:
    ids = {s.id for d, _, _ in GOLDEN.values() for s in decode_message(d).submessages}
    assert ids == set(SubmessageId) - {SubmessageId.DELETE, SubmessageId.RESET, SubmessageId.FRAGMENT}


def test_ping_outside_and_inside_the_session() -> None:
    for ping, session in ((g.PING_OUT_OF_SESSION, 0x80), (g.PING_IN_SESSION, 0x81)):
        header = decode_message(ping).header
        assert (header.session_id, header.stream_id, header.seq, header.client_key) == (session, STREAM_NONE, 0, None)
        assert payloads(ping) == [GetInfo(10, AGENT_OBJECT, 2)]
    assert AGENT_OBJECT.raw == 0xFFFD and AGENT_OBJECT.kind == ObjectKind.AGENT
    assert payloads(g.PONG_OUT_OF_SESSION) == [Info(10, AGENT_OBJECT, 0, 0, availability=1)]
    assert payloads(g.PONG_IN_SESSION) == [Info(10, AGENT_OBJECT, 0, 1, availability=1)]
    assert decode_message(g.PONG_IN_SESSION).header.session_id == 0x81


def test_create_client_and_status_agent() -> None:
    assert payloads(g.CREATE_CLIENT) == [CreateClient(b"\0\0\0\4", 0x81, 508)]
    assert decode_message(g.CREATE_CLIENT).header.session_id == 0x80
    assert payloads(g.STATUS_AGENT) == [StatusAgent()]
    assert decode_message(g.STATUS_AGENT).header.session_id == 0x81  # PX4 ignores it stamped 0x80


def test_participant_by_xml() -> None:
    header = decode_message(g.CREATE_PARTICIPANT).header
    assert (header.stream_id, header.seq) == (STREAM_RELIABLE, 0)
    (create,) = payloads(g.CREATE_PARTICIPANT)
    assert isinstance(create, Create)
    assert (create.request_id, create.object_id, create.kind) == (10, ObjectId(1, ObjectKind.PARTICIPANT), 1)
    assert (create.reuse, create.replace, create.domain_id, create.parent) == (False, True, 0, None)
    assert create.representation.format == RepresentationFormat.XML
    xml = create.representation.text
    assert xml == "<dds><participant><rtps><name>px4_3/px4_micro_xrce_dds</name></rtps></participant></dds>"
    assert participant_name_from_xml(xml) == "px4_3/px4_micro_xrce_dds"
    assert payloads(g.STATUS_PARTICIPANT) == [Status(10, ObjectId(1, ObjectKind.PARTICIPANT))]


def test_reader_triple_topic_subscriber_datareader() -> None:
    topic, subscriber, reader = payloads(g.CREATE_READER_TRIPLE)
    assert topic.object_id == ObjectId(0x800, ObjectKind.TOPIC) and topic.object_id.raw == 0x8002
    assert topic.parent == ObjectId(1, ObjectKind.PARTICIPANT)
    assert TopicBinary.decode(topic.representation.blob) == TopicBinary(
        "rt/px4_3/fmu/in/register_ext_component_request_v1", "px4_msgs::msg::dds_::RegisterExtComponentRequest_"
    )
    assert (subscriber.request_id, subscriber.object_id.raw, subscriber.parent.raw) == (12, 0x8004, 0x0011)
    assert GroupBinary.decode(subscriber.representation.blob) == GroupBinary()
    assert (reader.request_id, reader.object_id.raw, reader.parent.raw) == (13, 0x8006, 0x8004)
    endpoint = EndpointBinary.decode(reader.representation.blob, reader=True)
    assert endpoint.topic_id.raw == 0x8002
    assert (endpoint.qos.flags, endpoint.qos.history_depth, endpoint.qos.reliable) == (2, 4, False)


def test_read_data_after_the_reader() -> None:
    read, topic, _subscriber, _reader = payloads(g.READ_DATA_AND_READER_TRIPLE)
    assert isinstance(read, ReadData)
    assert (read.request_id, read.object_id.raw, read.preferred_stream, read.data_format) == (14, 0x8006, 1, 0)
    assert read.content_filter is None
    assert read.delivery_control.max_samples == 0xFFFF and read.delivery_control.min_pace_period == 0
    assert TopicBinary.decode(topic.representation.blob).topic_name == "rt/px4_3/fmu/in/unregister_ext_component"


def test_writer_triple_topic_publisher_datawriter() -> None:
    read, topic, publisher, writer = payloads(g.READ_DATA_AND_WRITER_TRIPLE)
    assert (read.request_id, read.object_id.raw) == (0xA2, 0x8256)
    assert (
        TopicBinary.decode(topic.representation.blob).topic_name == "rt/px4_3/fmu/out/register_ext_component_reply_v1"
    )
    assert (publisher.request_id, publisher.object_id, publisher.kind) == (164, ObjectId(0x0D2, 3), 3)
    assert (writer.request_id, writer.object_id.raw, writer.parent.raw) == (165, 0x0D25, 0x0D23)
    endpoint = EndpointBinary.decode(writer.representation.blob, reader=False)
    assert endpoint.topic_id.raw == 0x0D22 and endpoint.qos.flags == 10 and endpoint.ownership_strength is None


def test_replier_for_the_vehicle_command_service() -> None:
    (replier,) = payloads(g.CREATE_REPLIER)
    assert (replier.request_id, replier.object_id.raw, replier.kind) == (244, 0x8008, ObjectKind.REPLIER)
    assert ServiceBinary.decode(replier.representation.blob) == ServiceBinary(
        "vehicle_command",
        "px4_msgs::srv::dds_::VehicleCommand_Request_",
        "px4_msgs::srv::dds_::VehicleCommand_Response_",
        "rq/px4_3/fmu/vehicle_commandRequest",
        "rr/px4_3/fmu/vehicle_commandReply",
    )


@pytest.mark.parametrize(
    ("name", "request_id", "writer", "size", "seq"),
    [
        ("WRITE_ODOMETRY", 261, 0x1215, 114, 15),
        ("WRITE_STATUS", 262, 0x1265, 81, 16),
        ("WRITE_ATTITUDE", 255, 0x10E5, 49, 9),
        ("WRITE_COMMAND_ACK", 257, 0x1125, 25, 11),
    ],
)
def test_px4_samples(name: str, request_id: int, writer: int, size: int, seq: int) -> None:
    datagram = getattr(g, name)
    header = decode_message(datagram).header
    assert (header.stream_id, header.seq) == (STREAM_BEST_EFFORT, seq)
    (sample,) = payloads(datagram)
    assert isinstance(sample, WriteData)
    assert (sample.request_id, sample.object_id.raw, len(sample.body), sample.data_format) == (
        request_id,
        writer,
        size,
        0,
    )
    assert sample.object_id.kind == ObjectKind.DATAWRITER


def test_agent_samples_carry_the_read_data_request_id() -> None:
    (mode,) = payloads(g.DATA_OFFBOARD_MODE)
    assert isinstance(mode, Data) and (mode.request_id, mode.object_id.raw) == (0x32, 0x8096)
    assert mode.body == bytes(8) + bytes([0, 0, 0, 0, 0, 0, 1])  # timestamp 0, ..., direct_actuator
    (motors,) = payloads(g.DATA_MOTORS)
    assert (motors.request_id, motors.object_id.raw, len(motors.body)) == (0x6E, 0x8186, 68)
    assert struct.unpack_from("<Q", motors.body)[0] == 0  # timestamp 0: PX4 stamps it on arrival
    (command,) = payloads(g.DATA_COMMAND_176)
    assert struct.unpack_from("<I", command.body, 44)[0] == 176
    (arm,) = payloads(g.DATA_COMMAND_400)
    assert struct.unpack_from("<I", arm.body, 44)[0] == 400 and decode_message(g.DATA_COMMAND_400).header.seq == 229
    (thrust,) = payloads(g.DATA_THRUST)
    assert decode_message(g.DATA_THRUST).header.seq == 2354 and thrust.object_id.raw == 0x8166
    (request,) = payloads(g.DATA_SERVICE_REQUEST)
    assert request.object_id.raw == 0x8008 and decode_message(g.DATA_SERVICE_REQUEST).header.stream_id == 0x80
    (reply,) = payloads(g.WRITE_SERVICE_REPLY)
    assert reply.object_id.raw == 0x8008 and reply.request_id == 14980


def test_time_sync_pair() -> None:
    (stamp,) = payloads(g.TIMESTAMP)
    assert stamp == Timestamp(Time(0, 108_000_000))
    (reply,) = payloads(g.TIMESTAMP_REPLY)
    assert isinstance(reply, TimestampReply)
    assert reply.originate == stamp.transmit
    assert reply.transmit.to_ns() - reply.receive.to_ns() == 0x0E61C490 - 0x0E61AF77  # 5.4 us in the agent


def test_reliability_exchange() -> None:
    assert payloads(g.ACKNACK_FIRST) == [AckNack(1, 0, STREAM_RELIABLE)]
    assert payloads(g.HEARTBEAT_AGENT) == [Heartbeat(3, 3, STREAM_RELIABLE)]
    assert payloads(g.ACKNACK_NACK_PX4) == [AckNack(3, 0x0001, STREAM_RELIABLE)]
    retransmitted = decode_message(g.STATUS_RETRANSMISSION)
    assert (retransmitted.header.stream_id, retransmitted.header.seq) == (STREAM_RELIABLE, 3)
    assert [(s.request_id, s.object_id.raw) for s in payloads(g.STATUS_RETRANSMISSION)] == [
        (19, 0x8022),
        (20, 0x8024),
        (21, 0x8026),
    ]
    assert payloads(g.HEARTBEAT_PX4) == [Heartbeat(5, 5, STREAM_RELIABLE)]
    assert payloads(g.ACKNACK_NACK_AGENT) == [AckNack(5, 0x0001, STREAM_RELIABLE)]


def test_nack_bitmap_byte_order() -> None:
    """Bit i asks for first + i; the two bytes read as (b0 << 8) | b1."""
    datagram = bytes.fromhex("810000000a01050007000102" + "80")
    (acknack,) = payloads(datagram)
    assert acknack.nack_bitmap == 0x0102
