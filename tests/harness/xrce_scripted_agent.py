"""A minimal DDS-XRCE agent for driving the SITL's PX4 client in tests, built from tiltlink.wire.xrce alone: it
answers pings, CREATE_CLIENT (STATUS_AGENT stamped 0x81), every CREATE (STATUS on its reliable stream, and an
ACKNACK), TIMESTAMP (TIMESTAMP_REPLY in its own clock), keeps the READ_DATA request ids by topic and decodes the
client's WRITE_DATA by the topic names of the CREATEs. Switches let a test make it misbehave.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass, field
from typing import Any

from tiltlink.wire.cdr import Layout
from tiltlink.wire.xrce import MessageHeader, decode_message, decode_payload, encode_datagram
from tiltlink.wire.xrce.data_payloads import AckNack, Data, Heartbeat, ReadData, WriteData
from tiltlink.wire.xrce.entity_binary import TopicBinary
from tiltlink.wire.xrce.entity_payloads import Create
from tiltlink.wire.xrce.message import STREAM_BEST_EFFORT, STREAM_NONE, STREAM_RELIABLE
from tiltlink.wire.xrce.objects import ObjectId, ObjectKind
from tiltlink.wire.xrce.session_payloads import (
    CreateClient,
    Delete,
    GetInfo,
    Info,
    Status,
    StatusAgent,
    Timestamp,
)
from tiltlink.wire.xrce.streams import BestEffortInput, ReliableInput
from tiltlink.wire.xrce.timesync import timestamp_reply


@dataclass
class ScriptedAgent:
    clock_ns: int = 5_000_000_000_000
    """The agent's clock [ns] (a test moves it)."""
    answer_pings: bool = True
    status_agent_session: int = 0x81
    acknack: bool = True
    topics: dict[int, str] = field(default_factory=dict)
    """Object number -> topic name (from CREATE TOPIC)."""
    creates: list[Create] = field(default_factory=list)
    reads: dict[str, ReadData] = field(default_factory=dict)
    """Topic name (``rt/...``) or ``service`` -> the READ_DATA for its reader."""
    writes: list[tuple[str, bytes, int]] = field(default_factory=list)
    """(topic name, body, best-effort seq) of every WRITE_DATA."""
    replies: list[bytes] = field(default_factory=list)
    deletes: list[Delete] = field(default_factory=list)
    pings: int = 0
    timestamps: int = 0
    log: list[tuple[str, Any]] = field(default_factory=list)
    """(what, payload) of everything received, in order."""
    be_in: BestEffortInput = field(default_factory=lambda: BestEffortInput(adopt_first=True))
    _rel_in: ReliableInput[Any] = field(default_factory=ReliableInput)
    _rel_seq: int = 0
    _be_seq: int = 0

    def receive(self, datagram: bytes) -> list[bytes]:
        m = decode_message(datagram)
        out: list[bytes] = []
        if m.header.stream_id == STREAM_RELIABLE:
            delivered = self._rel_in.receive(m.header.seq, m.submessages)
            if self.acknack:
                first, bitmap = self._rel_in.acknack()
                out.append(self._control(AckNack(first, bitmap, STREAM_RELIABLE)))
        elif m.header.stream_id == STREAM_BEST_EFFORT:
            if not self.be_in.accept(m.header.seq):
                return out
            delivered = [m.submessages]
        else:
            delivered = [m.submessages]
        for subs in delivered:
            for sub in subs:
                out.extend(self._on(decode_payload(sub), m.header))
        return out

    def _control(self, payload: Any, session: int = 0x81) -> bytes:
        return encode_datagram(MessageHeader(session, STREAM_NONE, 0), [payload], pad_end=True)

    def _reliable(self, payload: Any) -> bytes:
        seq, self._rel_seq = self._rel_seq, (self._rel_seq + 1) % 65536
        return encode_datagram(MessageHeader(0x81, STREAM_RELIABLE, seq), [payload], pad_end=True)

    def data(self, topic: str, layout: Layout, fields: dict[str, Any], seq: int | None = None) -> bytes:
        """A DATA for PX4's reader of ``topic`` (``rt/...``) on stream 0x01."""
        read = self.reads[topic]
        if seq is None:
            seq, self._be_seq = self._be_seq, (self._be_seq + 1) % 65536
        body = layout.encode_body(fields)
        sample = Data(read.request_id, read.object_id, body)
        return encode_datagram(MessageHeader(0x81, STREAM_BEST_EFFORT, seq), [sample], pad_end=True)

    def _on(self, p: Any, header: MessageHeader) -> list[bytes]:
        self.log.append((type(p).__name__, p))
        if isinstance(p, GetInfo):
            self.pings += 1
            if not self.answer_pings:
                return []
            in_session = header.session_id == 0x81
            return [self._control(Info(p.request_id, implementation_status=1 if in_session else 0),
                                  session=header.session_id)]  # fmt: skip
        if isinstance(p, CreateClient):
            self._rel_in = ReliableInput()
            self._rel_seq = 0
            self.be_in = BestEffortInput(adopt_first=True)
            return [self._control(StatusAgent(), session=self.status_agent_session)]
        if isinstance(p, Create):
            self.creates.append(p)
            if p.kind == ObjectKind.TOPIC and p.representation.blob is not None:
                self.topics[p.object_id.number] = TopicBinary.decode(p.representation.blob).topic_name
            return [self._reliable(Status(p.request_id, p.object_id))]
        if isinstance(p, ReadData):
            if p.object_id.kind == ObjectKind.REPLIER:
                self.reads["service"] = p
            else:
                self.reads[self.topics[p.object_id.number]] = p
            return []
        if isinstance(p, WriteData):
            if p.object_id.kind == ObjectKind.REPLIER:
                self.replies.append(p.body)
            else:
                self.writes.append((self.topics.get(p.object_id.number, "?"), p.body, header.seq))
            return []
        if isinstance(p, Timestamp):
            self.timestamps += 1
            return [self._control(timestamp_reply(p, self.clock_ns, self.clock_ns))]
        if isinstance(p, Heartbeat) and p.stream_id == STREAM_RELIABLE:
            self._rel_in.on_heartbeat(p.first_unacked, p.last_unacked)
            first, bitmap = self._rel_in.acknack()
            return [self._control(AckNack(first, bitmap, STREAM_RELIABLE))]
        if isinstance(p, Delete):
            self.deletes.append(p)
        return []

    def service_request(self, layout: Layout, fields: dict[str, Any], identity: bytes) -> bytes:
        read = self.reads["service"]
        body = identity + layout.encode_body(fields)
        return self._reliable(Data(read.request_id, ObjectId(read.object_id.number, ObjectKind.REPLIER), body))

    def topic_names(self) -> list[str]:
        return [self.topics[c.object_id.number] for c in self.creates if c.kind == ObjectKind.TOPIC]


def free_udp_socket() -> tuple[socket.socket, int]:
    """A UDP socket bound to a free port on 127.0.0.1, and that port (the scripted agent's address)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s, s.getsockname()[1]
