"""The agent session against a scripted PX4 made of the golden datagrams (re-stamped where the script needs
consecutive reliable sequence numbers): every answer PX4 accepted is produced byte for byte."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from tests.harness import xrce_golden as g
from tiltlink.link.xrce.events import ClientConnected, ClientDisconnected, EntityCreated, ReaderReady, SampleReceived
from tiltlink.link.xrce.session import HEARTBEAT_INTERVAL_NS, AgentSession
from tiltlink.wire.xrce import decode_message, decode_payload, encode_datagram
from tiltlink.wire.xrce.data_payloads import AckNack, Data, ReadData, WriteData
from tiltlink.wire.xrce.entity_binary import EndpointBinary, TopicBinary
from tiltlink.wire.xrce.entity_payloads import Create, Representation, RepresentationFormat
from tiltlink.wire.xrce.fragments import split_into_fragments
from tiltlink.wire.xrce.message import (
    STREAM_BEST_EFFORT,
    STREAM_NONE,
    STREAM_RELIABLE,
    MessageHeader,
    encode_submessages,
)
from tiltlink.wire.xrce.objects import CLIENT_OBJECT, ObjectId, ObjectKind
from tiltlink.wire.xrce.session_payloads import Delete, TimestampReply

PX4 = ("127.0.0.1", 40001)
OTHER = ("127.0.0.1", 40002)
T0 = 1_798_055_760_241_282_935  # the agent's clock in the golden TIMESTAMP_REPLY [ns]
READER_TOPIC = "rt/px4_3/fmu/in/register_ext_component_request_v1"
ODOMETRY = "rt/px4_3/fmu/out/vehicle_odometry"
GOLDEN_INPUTS = [v for k, v in vars(g).items() if k.isupper() and isinstance(v, bytes)]


def header(stream: int, seq: int) -> MessageHeader:
    return MessageHeader(0x81, stream, seq)


def restamp(datagram: bytes, seq: int) -> bytes:
    msg = decode_message(datagram)
    return encode_datagram(header(msg.header.stream_id, seq), msg.submessages)


def payloads(datagram: bytes) -> list:
    return [decode_payload(s) for s in decode_message(datagram).submessages]


def odometry_entities(seq: int) -> bytes:
    """PX4's topic + data writer for vehicle_odometry (writer 0x121 as in the golden WRITE_DATA)."""
    participant = ObjectId(1, ObjectKind.PARTICIPANT)
    topic = Create(300, ObjectId(0x121, ObjectKind.TOPIC), ObjectKind.TOPIC,
                   Representation(3, TopicBinary(ODOMETRY, "px4_msgs::msg::dds_::VehicleOdometry_").encode()),
                   participant)  # fmt: skip
    writer = Create(301, ObjectId(0x121, ObjectKind.DATAWRITER), ObjectKind.DATAWRITER,
                    Representation(3, EndpointBinary(topic.object_id).encode(reader=False)),
                    ObjectId(0x121, ObjectKind.PUBLISHER))  # fmt: skip
    return encode_datagram(header(STREAM_RELIABLE, seq), [topic, writer])


def connected() -> AgentSession:
    agent = AgentSession()
    assert agent.receive(g.PING_OUT_OF_SESSION, PX4, T0).replies == [g.PONG_OUT_OF_SESSION]
    out = agent.receive(g.CREATE_CLIENT, PX4, T0)
    assert out.replies == [g.STATUS_AGENT]
    assert out.events == [ClientConnected(b"\0\0\0\4", 0x81, 508)]
    out = agent.receive(g.CREATE_PARTICIPANT, PX4, T0)
    assert out.replies == [g.STATUS_PARTICIPANT, g.ACKNACK_FIRST]
    assert out.events == [EntityCreated(ObjectId(1, 1), ObjectKind.PARTICIPANT, "px4_3/px4_micro_xrce_dds", None)]
    return agent


def test_participant_by_reference_is_answered_as_by_xml() -> None:
    """``UXRCE_DDS_PTCFG`` = 2: PX4 names a participant profile (``px4_participant``) instead of sending XML; the
    agent answers the same STATUS OK and ACKNACK, and the session goes on (a reader triple is created)."""
    agent = AgentSession()
    agent.receive(g.CREATE_CLIENT, PX4, T0)
    by_reference = Create(10, ObjectId(1, ObjectKind.PARTICIPANT), ObjectKind.PARTICIPANT,
                          Representation(RepresentationFormat.REFERENCE, "px4_participant"), domain_id=0)  # fmt: skip
    out = agent.receive(encode_datagram(header(STREAM_RELIABLE, 0), [by_reference]), PX4, T0)
    assert out.replies == [g.STATUS_PARTICIPANT, g.ACKNACK_FIRST] and agent.bad_submessages == 0
    assert out.events == [EntityCreated(ObjectId(1, 1), ObjectKind.PARTICIPANT, "px4_participant", None)]
    out = agent.receive(restamp(g.CREATE_READER_TRIPLE, 1), PX4, T0)
    assert [e.name for e in out.events] == [READER_TOPIC, None, READER_TOPIC]


def test_connect_ping_and_time_sync() -> None:
    agent = connected()
    (reply,) = agent.receive(g.TIMESTAMP, PX4, T0).replies
    (stamp,) = payloads(reply)
    (golden,) = payloads(g.TIMESTAMP_REPLY)
    assert isinstance(stamp, TimestampReply)
    assert (stamp.originate, stamp.receive) == (golden.originate, golden.receive)
    assert reply[:4] == g.TIMESTAMP_REPLY[:4]
    assert agent.receive(g.PING_IN_SESSION, PX4, T0).replies == [g.PONG_IN_SESSION]


def test_entities_readers_samples_and_reliability() -> None:
    agent = connected()
    out = agent.receive(restamp(g.CREATE_READER_TRIPLE, 1), PX4, T0)
    statuses, acknack = out.replies
    assert [(s.request_id, s.object_id.raw) for s in payloads(statuses)] == [(11, 0x8002), (12, 0x8004), (13, 0x8006)]
    assert decode_message(statuses).header == header(STREAM_RELIABLE, 1)
    assert payloads(acknack)[0].first_unacked == 2
    assert [e.name for e in out.events] == [READER_TOPIC, None, READER_TOPIC]

    out = agent.receive(restamp(g.READ_DATA_AND_READER_TRIPLE, 2), PX4, T0)
    assert out.events[0] == ReaderReady(READER_TOPIC, ObjectId(0x800, ObjectKind.DATAREADER), 14, STREAM_BEST_EFFORT)
    sample = agent.publish(READER_TOPIC, b"\1\2\3\4", T0)
    assert decode_message(sample).header == header(STREAM_BEST_EFFORT, 0)
    assert payloads(sample) == [Data(14, ObjectId(0x800, ObjectKind.DATAREADER), b"\1\2\3\4")]
    assert agent.publish("rt/px4_3/fmu/in/nobody_reads_this", b"", T0) is None

    our_seq3 = agent.receive(restamp(g.READ_DATA_AND_WRITER_TRIPLE, 3), PX4, T0).replies[0]
    # PX4 acknowledged up to 2 and asks for our 3 again; still unacknowledged a heartbeat later: the golden one
    assert agent.receive(g.ACKNACK_NACK_PX4, PX4, T0).replies == [our_seq3]
    assert agent.tick(T0 + HEARTBEAT_INTERVAL_NS - 1) == []
    assert agent.tick(T0 + HEARTBEAT_INTERVAL_NS) == [g.HEARTBEAT_AGENT]
    agent.receive(encode_datagram(header(STREAM_NONE, 0), [AckNack(4, 0, STREAM_RELIABLE)]), PX4, T0)
    assert agent.tick(T0 + 3 * HEARTBEAT_INTERVAL_NS) == []

    agent.receive(odometry_entities(4), PX4, T0)
    out = agent.receive(g.WRITE_ODOMETRY, PX4, T0)
    assert [type(e) for e in out.events] == [SampleReceived] and out.events[0].topic == ODOMETRY
    assert len(out.events[0].body) == 114
    assert agent.receive(g.WRITE_ODOMETRY, PX4, T0).events == [] and agent.stale_samples == 1  # duplicate

    # PX4's reliable message 5 lost: its HEARTBEAT(5, 5) gets the golden ACKNACK asking for 5
    assert agent.receive(g.HEARTBEAT_PX4, PX4, T0).replies == [g.ACKNACK_NACK_AGENT]


def test_service_request_and_reply_by_name() -> None:
    agent = connected()
    agent.receive(restamp(g.CREATE_REPLIER, 1), PX4, T0)
    replier = ObjectId(0x800, ObjectKind.REPLIER)
    read = encode_datagram(header(STREAM_RELIABLE, 2), [ReadData(245, replier, STREAM_RELIABLE)])
    (ready,) = agent.receive(read, PX4, T0).events
    assert ready == ReaderReady("rq/px4_3/fmu/vehicle_commandRequest", replier, 245, STREAM_RELIABLE)
    request = agent.publish(ready.topic, b"body", T0)
    assert decode_message(request).header.stream_id == STREAM_RELIABLE
    out = agent.receive(restamp(g.WRITE_SERVICE_REPLY, 3), PX4, T0)
    assert [e.topic for e in out.events] == ["rr/px4_3/fmu/vehicle_commandReply"]


def test_second_client_ignored_and_counted_until_the_first_deletes_its_session() -> None:
    agent = connected()
    other_key = g.CREATE_CLIENT[:19] + b"\x09" + g.CREATE_CLIENT[20:]
    assert agent.receive(g.CREATE_CLIENT, OTHER, T0).replies == []
    assert agent.receive(other_key, PX4, T0).replies == []
    assert agent.receive(g.PING_OUT_OF_SESSION, OTHER, T0).replies == []
    assert agent.receive(g.WRITE_ODOMETRY, OTHER, T0).events == []
    assert agent.ignored == 4
    delete = encode_datagram(header(STREAM_NONE, 0), [Delete(0x0002, CLIENT_OBJECT)])
    out = agent.receive(delete, PX4, T0)
    assert out.events == [ClientDisconnected(b"\0\0\0\4")]
    assert [type(p).__name__ for p in payloads(out.replies[0])] == ["Status"]
    assert agent.receive(g.CREATE_CLIENT, OTHER, T0).replies == [g.STATUS_AGENT]


def test_reconnect_starts_the_streams_again() -> None:
    agent = connected()
    agent.receive(restamp(g.CREATE_READER_TRIPLE, 1), PX4, T0)
    agent.receive(g.CREATE_CLIENT, PX4, T0)
    assert agent.receive(g.CREATE_PARTICIPANT, PX4, T0).replies == [g.STATUS_PARTICIPANT, g.ACKNACK_FIRST]


def test_garbage_is_counted_never_raised() -> None:
    agent = connected()
    assert agent.receive(b"\x81", PX4, T0).replies == [] and agent.bad_datagrams == 1
    assert agent.receive(bytes.fromhex("81010000" + "0701ff00"), PX4, T0).replies == []
    assert agent.bad_datagrams == 2 and "runs past" in agent.last_error
    agent.receive(bytes.fromhex("81010100" + "07010200" + "0000"), PX4, T0)  # WRITE_DATA too short for its ids
    assert agent.bad_submessages == 1


def test_fragmented_create_reassembled_out_of_order() -> None:
    agent = connected()
    content = encode_submessages(decode_message(g.CREATE_READER_TRIPLE).submessages)
    pieces = split_into_fragments(content, 100)
    datagrams = [encode_datagram(header(STREAM_RELIABLE, 1 + i), [p]) for i, p in enumerate(pieces)]
    events = []
    for i in reversed(range(len(datagrams))):
        events += agent.receive(datagrams[i], PX4, T0).events
    assert [e.name for e in events if isinstance(e, EntityCreated)] == [READER_TOPIC, None, READER_TOPIC]


def test_write_data_formats_are_kept() -> None:
    assert WriteData(1, ObjectId(1, 5), b"").data_format == 0
    assert RepresentationFormat.BINARY == 3


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.binary(max_size=80), st.sampled_from(GOLDEN_INPUTS)), max_size=8), st.data())
def test_any_datagram_sequence_never_raises(datagrams: list[bytes], data: st.DataObject) -> None:
    agent = connected()
    for datagram in datagrams:
        if data.draw(st.booleans()):
            datagram = datagram[: data.draw(st.integers(0, len(datagram)))]
        agent.receive(datagram, PX4, T0)
        agent.tick(T0 + HEARTBEAT_INTERVAL_NS)


def _odometry_at(seq: int) -> bytes:
    return encode_datagram(header(STREAM_BEST_EFFORT, seq), decode_message(g.WRITE_ODOMETRY).submessages)


def test_a_best_effort_stream_starting_near_65535_wraps_without_losing_a_sample() -> None:
    agent = connected()
    agent.receive(odometry_entities(1), PX4, T0)
    seqs = (65533, 65534, 65535, 0, 1, 2)
    taken = [
        s for s in seqs if any(isinstance(e, SampleReceived) for e in agent.receive(_odometry_at(s), PX4, T0).events)
    ]
    assert taken == [65533, 65534, 65535, 0, 1, 2] and agent.stale_samples == 0


def test_older_best_effort_samples_across_the_wrap_are_dropped() -> None:
    agent = connected()
    agent.receive(odometry_entities(1), PX4, T0)
    for seq in (65534, 1):
        agent.receive(_odometry_at(seq), PX4, T0)
    assert agent.receive(_odometry_at(65535), PX4, T0).events == []
    assert agent.receive(_odometry_at(1), PX4, T0).events == [] and agent.stale_samples == 2
