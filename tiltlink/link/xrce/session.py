"""The agent side of one DDS-XRCE client session (PX4's uXRCE-DDS client), as a pure object: a datagram in gives
the datagrams to send back and the events it caused; no socket, no clock (the caller passes its time in ns).

What it answers, as the notes on PX4 observed it and the DDS-XRCE 1.0 standard say:
- pings (GET_INFO to the agent): INFO with availability 1, ``implementation_status`` 1 in session, 0 outside,
  stamped with the session id the ping carried;
- CREATE_CLIENT: STATUS_AGENT OK stamped with the client's session id (PX4 ignores one stamped 0x80);
- every CREATE (participant by XML, reference or binary; topic, publisher, subscriber, data writer / reader,
  requester / replier): STATUS OK on the reliable stream, one reply message per request message;
- DELETE of the client (0xFFFE): STATUS on the session-control stream, the session ends;
- TIMESTAMP: TIMESTAMP_REPLY with the agent's time (or the client's own, ``echo_client_clock``);
- reliable messages: ACKNACK at once, HEARTBEAT from PX4: ACKNACK, ACKNACK from PX4: the messages it asks for
  again; FRAGMENTs reassembled (bounded);
- READ_DATA: remembered per topic, so that ``publish`` sends DATA with that request id on that stream;
- WRITE_DATA: ``SampleReceived`` with the topic name found from PX4's CREATEs (ids are build-specific); a
  best-effort stream starts at its first message's number (PX4 starts at 0; a client starting near 65535 would
  otherwise lose every sample before its wrap), then takes only newer ones (16-bit serial-number arithmetic).

One client at a time: datagrams from another address or key while a session is bound are ignored and counted
(``ignored``). Decoding failures are counted (``bad_datagrams``, ``bad_submessages``) with ``last_error``.
"""

from __future__ import annotations

import struct
from collections.abc import Hashable
from dataclasses import dataclass, field

from tiltlink.link.xrce.events import (
    ClientConnected,
    ClientDisconnected,
    EntityCreated,
    ReaderReady,
    SampleReceived,
    SessionEvent,
)
from tiltlink.wire.xrce.codec import Payload, decode_payload, encode_datagram
from tiltlink.wire.xrce.data_payloads import FORMAT_DATA, AckNack, Data, Fragment, Heartbeat, ReadData, WriteData
from tiltlink.wire.xrce.entity_binary import EndpointBinary, ServiceBinary, TopicBinary
from tiltlink.wire.xrce.entity_payloads import Create, participant_name_from_xml
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.fragments import FragmentAssembler
from tiltlink.wire.xrce.message import (
    FLAG_LITTLE_ENDIAN,
    MAX_SUBMESSAGE_PAYLOAD,
    SESSION_KEY_THRESHOLD,
    STREAM_NONE,
    STREAM_RELIABLE,
    MessageHeader,
    Submessage,
    SubmessageId,
    decode_message,
    is_best_effort_stream,
    is_reliable_stream,
)
from tiltlink.wire.xrce.objects import AGENT_OBJECT, CLIENT_OBJECT, ObjectId, ObjectKind
from tiltlink.wire.xrce.session_payloads import CreateClient, Delete, GetInfo, Info, Status, StatusAgent, Timestamp
from tiltlink.wire.xrce.streams import BestEffortInput, BestEffortOutput, ReliableInput, ReliableOutput
from tiltlink.wire.xrce.timesync import timestamp_reply

HEARTBEAT_INTERVAL_NS = 100_000_000  # PX4 sent its HEARTBEATs 100-200 ms after a gap; the agent does the same
MAX_REPLIES_PER_MESSAGE = 30  # 30 STATUS of 12 bytes stay well inside PX4's 508-byte MTU
_BBH = struct.Struct("<BBH")  # the message header (session, stream, sequence) and a submessage's (id, flags, length)
_DATA_ID, _DATA_FLAGS = int(SubmessageId.DATA), FLAG_LITTLE_ENDIAN | FORMAT_DATA


@dataclass(frozen=True, slots=True)
class ReaderRoute:
    reader_id: ObjectId
    request_id: int
    stream_id: int
    #: a DATA payload's first 4 bytes for this reader (request id, big endian, and the object id; b"" when the
    #: request id is not 16 bits): ``Session.publish``'s best-effort fast path
    data_prefix: bytes = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ok = 0 <= self.request_id <= 0xFFFF
        object.__setattr__(
            self, "data_prefix", self.request_id.to_bytes(2, "big") + self.reader_id.to_bytes() if ok else b""
        )


@dataclass(slots=True)
class SessionOutput:
    """``replies``: datagrams for the sender of the datagram just handled; ``events``: what it caused."""

    replies: list[bytes] = field(default_factory=list)
    events: list[SessionEvent] = field(default_factory=list)


class AgentSession:
    """One PX4 client at a time. ``address``: whatever identifies the sender (e.g. a UDP (host, port))."""

    def __init__(self, max_reassembled: int = 64 * 1024, echo_client_clock: bool = False) -> None:
        self.max_reassembled = max_reassembled
        #: answer TIMESTAMP with the client's own time (offset about -RTT/2): PX4's samples then keep PX4's clock
        #: instead of moving with every re-sync of its filter
        self.echo_client_clock = echo_client_clock
        self.address: Hashable | None = None
        self.client_key: bytes | None = None
        self.session_id = 0
        self.connected = False
        self.ignored = 0  # datagrams from a second client (other address or key)
        self.bad_datagrams = 0
        self.bad_submessages = 0
        self.stale_samples = 0  # best-effort samples not newer than the last
        self.dropped_replies = 0  # replies not sent: the reliable output window was full
        self.last_error = ""
        self._reset_streams()

    def _reset_streams(self) -> None:
        self.reliable_in: ReliableInput[tuple[Submessage, ...]] = ReliableInput()
        self.reliable_out: ReliableOutput[bytes] = ReliableOutput(window=64)
        self.best_effort_in: dict[int, BestEffortInput] = {}
        self.best_effort_out = BestEffortOutput()
        self.assembler = FragmentAssembler(self.max_reassembled)
        self.topics: dict[ObjectId, tuple[str, str | None]] = {}  # topic id -> (name, type)
        self.services: dict[ObjectId, ServiceBinary] = {}  # replier / requester id -> its description
        self.writers: dict[ObjectId, str] = {}  # data writer (or replier) id -> topic name of its samples
        self.readers: dict[ObjectId, str] = {}  # data reader id -> topic name
        self.routes: dict[str, ReaderRoute] = {}  # topic name -> where PX4 reads it
        self._last_reliable_send_ns = 0

    # --- the header the agent stamps -------------------------------------------------------------------------
    def _header(self, stream_id: int, seq: int = 0, session_id: int | None = None) -> MessageHeader:
        sid = self.session_id if session_id is None else session_id
        return MessageHeader(sid, stream_id, seq, self.client_key if sid < SESSION_KEY_THRESHOLD else None)

    def _control(self, payloads: list[Payload], session_id: int | None = None) -> bytes:
        return encode_datagram(self._header(STREAM_NONE, 0, session_id), payloads)

    def _reliable(self, payloads: list[Payload], now_ns: int) -> bytes | None:
        try:
            datagram = self.reliable_out.push(lambda seq: encode_datagram(self._header(STREAM_RELIABLE, seq), payloads))
        except XrceError as exc:
            self.dropped_replies += 1
            self.last_error = str(exc)
            return None
        self._last_reliable_send_ns = now_ns
        return datagram

    # --- input -------------------------------------------------------------------------------------------------
    def receive(self, datagram: bytes, address: Hashable, now_ns: int) -> SessionOutput:
        out = SessionOutput()
        try:
            msg = decode_message(datagram)
        except XrceError as exc:
            self.bad_datagrams += 1
            self.last_error = str(exc)
            return out
        header = msg.header
        subs = msg.submessages
        mine = self.connected and address == self.address and header.session_id == self.session_id
        if mine and header.client_key is not None and header.client_key != self.client_key:
            mine = False
        if not mine:
            self._outside_session(subs, header, address, now_ns, out)
            return out
        if is_reliable_stream(header.stream_id):
            for delivered in self.reliable_in.receive(header.seq, subs):
                self._handle_all(delivered, header, now_ns, out)
            out.replies.append(self._acknack())
        elif is_best_effort_stream(header.stream_id):
            stream = self.best_effort_in.setdefault(header.stream_id, BestEffortInput(adopt_first=True))
            if stream.accept(header.seq):
                self._handle_all(subs, header, now_ns, out)
            else:
                self.stale_samples += 1
        else:
            self._handle_all(subs, header, now_ns, out)
        return out

    def _outside_session(
        self, subs: tuple[Submessage, ...], header: MessageHeader, address: Hashable, now_ns: int, out: SessionOutput
    ) -> None:
        """Pings and CREATE_CLIENT; anything else from a second client (or before a session) is ignored."""
        other_client = self.connected and address != self.address
        for sub in subs:
            payload = self._decode(sub)
            if isinstance(payload, CreateClient):
                if self.connected and (address != self.address or payload.client_key != self.client_key):
                    self.ignored += 1
                    continue
                self._connect(payload, address, out)
            elif isinstance(payload, GetInfo) and payload.object_id == AGENT_OBJECT and not other_client:
                out.replies.append(
                    self._control([Info(payload.request_id, implementation_status=0)], header.session_id)
                )
            elif payload is not None:
                self.ignored += 1

    def _connect(self, request: CreateClient, address: Hashable, out: SessionOutput) -> None:
        self.address, self.client_key, self.session_id = address, request.client_key, request.session_id
        self.connected = True
        self._reset_streams()
        out.replies.append(self._control([StatusAgent()]))
        out.events.append(ClientConnected(request.client_key, request.session_id, request.mtu))

    def _decode(self, sub: Submessage) -> Payload | None:
        try:
            return decode_payload(sub)
        except XrceError as exc:
            self.bad_submessages += 1
            self.last_error = str(exc)
            return None

    def _handle_all(self, subs: tuple[Submessage, ...], header: MessageHeader, now_ns: int, out: SessionOutput) -> None:
        reliable_replies: list[Payload] = []
        for sub in subs:
            payload = self._decode(sub)
            if payload is None:
                continue
            if isinstance(payload, Fragment):
                self._fragment(payload, header, now_ns, out)
                continue
            self._handle(payload, header, now_ns, out, reliable_replies)
            if not self.connected:
                return
        for i in range(0, len(reliable_replies), MAX_REPLIES_PER_MESSAGE):
            datagram = self._reliable(reliable_replies[i : i + MAX_REPLIES_PER_MESSAGE], now_ns)
            if datagram is not None:
                out.replies.append(datagram)

    def _fragment(self, fragment: Fragment, header: MessageHeader, now_ns: int, out: SessionOutput) -> None:
        try:
            joined = self.assembler.add(fragment)
            if joined is None:
                return
            subs = decode_message(self._header(header.stream_id, header.seq).to_bytes() + joined).submessages
        except XrceError as exc:
            self.bad_submessages += 1
            self.last_error = str(exc)
            return
        self._handle_all(subs, header, now_ns, out)

    def _handle(
        self, payload: Payload, header: MessageHeader, now_ns: int, out: SessionOutput, replies: list[Payload]
    ) -> None:
        if isinstance(payload, GetInfo):
            if payload.object_id == AGENT_OBJECT:
                out.replies.append(self._control([Info(payload.request_id, implementation_status=1)]))
        elif isinstance(payload, Timestamp):
            t_ns = payload.transmit.to_ns() if self.echo_client_clock else now_ns
            out.replies.append(self._control([timestamp_reply(payload, t_ns, t_ns)]))
        elif isinstance(payload, Create):
            replies.append(self._create(payload, out))
        elif isinstance(payload, ReadData):
            self._read_data(payload, out)
        elif isinstance(payload, WriteData):
            topic = self.writers.get(payload.object_id)
            if topic is not None:
                out.events.append(SampleReceived(topic, payload.body))
        elif isinstance(payload, AckNack):
            if payload.stream_id == STREAM_RELIABLE:
                out.replies.extend(self.reliable_out.on_acknack(payload.first_unacked, payload.nack_bitmap))
        elif isinstance(payload, Heartbeat):
            if payload.stream_id == STREAM_RELIABLE:
                for delivered in self.reliable_in.on_heartbeat(payload.first_unacked, payload.last_unacked):
                    self._handle_all(delivered, header, now_ns, out)
                out.replies.append(self._acknack())
        elif isinstance(payload, Delete):
            if payload.object_id == CLIENT_OBJECT:
                out.replies.append(self._control([Status(payload.request_id, payload.object_id)]))
                out.events.append(ClientDisconnected(self.client_key or b""))
                self.connected = False
                self.address = None
                self._reset_streams()
            else:
                replies.append(Status(payload.request_id, payload.object_id))

    def _acknack(self) -> bytes:
        first, bitmap = self.reliable_in.acknack()
        return self._control([AckNack(first, bitmap, STREAM_RELIABLE)])

    def _create(self, create: Create, out: SessionOutput) -> Status:
        name: str | None = None
        type_name: str | None = None
        rep = create.representation
        try:
            if create.kind == ObjectKind.PARTICIPANT:
                name = participant_name_from_xml(rep.text) if rep.format == 2 and rep.text else rep.text
            elif create.kind == ObjectKind.TOPIC and rep.blob is not None:
                topic = TopicBinary.decode(rep.blob)
                name, type_name = topic.topic_name, topic.type_name
                self.topics[create.object_id] = (name, type_name)
            elif create.kind in (ObjectKind.DATAWRITER, ObjectKind.DATAREADER) and rep.blob is not None:
                endpoint = EndpointBinary.decode(rep.blob, reader=create.kind == ObjectKind.DATAREADER)
                name, type_name = self.topics.get(endpoint.topic_id, (None, None))
                if name is not None:
                    table = self.writers if create.kind == ObjectKind.DATAWRITER else self.readers
                    table[create.object_id] = name
            elif create.kind in (ObjectKind.REPLIER, ObjectKind.REQUESTER) and rep.blob is not None:
                service = ServiceBinary.decode(rep.blob)
                self.services[create.object_id] = service
                name, type_name = service.service_name, service.request_type
                self.writers[create.object_id] = service.reply_topic or f"{service.service_name}Reply"
        except XrceError as exc:
            self.bad_submessages += 1
            self.last_error = f"CREATE {create.object_id}: {exc}"
        out.events.append(EntityCreated(create.object_id, create.kind, name, type_name))
        return Status(create.request_id, create.object_id)

    def _read_data(self, read: ReadData, out: SessionOutput) -> None:
        topic: str | None
        if read.object_id.kind in (ObjectKind.REPLIER, ObjectKind.REQUESTER):
            service = self.services.get(read.object_id)
            topic = (service.request_topic or f"{service.service_name}Request") if service else None
        else:
            topic = self.readers.get(read.object_id)
        if topic is None:
            return
        route = ReaderRoute(read.object_id, read.request_id, read.preferred_stream)
        self.routes[topic] = route
        out.events.append(ReaderReady(topic, route.reader_id, route.request_id, route.stream_id))

    # --- output ------------------------------------------------------------------------------------------------
    def publish(self, topic: str, body: bytes, now_ns: int) -> bytes | None:
        """A DATA datagram with ``body`` for PX4's reader of ``topic`` (to the session's address), or None if PX4
        has not asked for it (no READ_DATA yet) or no session is up."""
        route = self.routes.get(topic)
        if route is None or not self.connected:
            return None
        if is_reliable_stream(route.stream_id):
            return self._reliable([Data(route.request_id, route.reader_id, body)], now_ns)
        seq = self.best_effort_out.take()
        sid, key, prefix = self.session_id, self.client_key, route.data_prefix
        n = len(prefix) + len(body)
        if prefix and n <= MAX_SUBMESSAGE_PAYLOAD:
            # ``encode_datagram(header, [Data(...)])`` written out: every set point goes this way (tested equal)
            if sid >= SESSION_KEY_THRESHOLD:
                return _BBH.pack(sid, route.stream_id, seq) + _BBH.pack(_DATA_ID, _DATA_FLAGS, n) + prefix + body
            if key is not None and len(key) == 4:
                return _BBH.pack(sid, route.stream_id, seq) + key + _BBH.pack(_DATA_ID, _DATA_FLAGS, n) + prefix + body
        return encode_datagram(self._header(route.stream_id, seq), [Data(route.request_id, route.reader_id, body)])

    def tick(self, now_ns: int) -> list[bytes]:
        """Datagrams due by time alone (to the session's address): a HEARTBEAT while reliable messages stay
        unacknowledged for ``HEARTBEAT_INTERVAL_NS``."""
        pending = self.reliable_out.heartbeat()
        if not self.connected or pending is None or now_ns - self._last_reliable_send_ns < HEARTBEAT_INTERVAL_NS:
            return []
        self._last_reliable_send_ns = now_ns
        return [self._control([Heartbeat(pending[0], pending[1], STREAM_RELIABLE)])]
