"""PX4's uXRCE-DDS client (``uxrce_dds_client`` on eProsima's Micro-XRCE-DDS-Client), pure: datagrams and times
in, datagrams out; no sockets, no clock. The shell (sitl.xrce.role) sends what the methods return to the agent.

What it does, as PX4 does it towards the agent:

1. **Ping**: GET_INFO (session 0x80, object 0xFFFD) every 2 s until an INFO with availability >= 1 comes.
2. **CREATE_CLIENT** (cookie XRCE, version 1.0, vendor 0x010F, client key = instance + 1, session 0x81, MTU 508),
   again every second, 10 times at most, then back to pinging. A STATUS_AGENT counts only when stamped 0x81
   (one stamped 0x80 is ignored and counted).
3. **Participant** by XML on the reliable stream 0x80 (REPLACE), then **time sync** (sitl.xrce.timesync: 83
   TIMESTAMPs a second until 500 good samples, then 1/s), then the **entities** of sitl.xrce.entities, one
   reliable message per topic, each waiting for its STATUS (at most 1 s, else the session is deleted and it
   starts over); a READ_DATA after each reader travels in front of the next CREATE.
4. **Running**: telemetry as WRITE_DATA on stream 0x01 (bodies = CDR without the encapsulation header, stamps
   moved into the agent's clock); the agent's DATA is routed by its READ_DATA request id to ``on_sample``
   (best-effort DATA whose sequence number is not newer than the last is dropped); vehicle_command service
   requests (v1.15+) are answered with the matching vehicle_command_ack on the reliable stream.

Liveness (sitl.xrce.liveness): in-session pings while the agent sends no DATA (answer: INFO with
implementation_status 1), telemetry held while one waits; after four unanswered (about 6 s) a DELETE of the
session (object 0xFFFE) and pinging out of session again. The reliable output stream keeps
4 messages (PX4's history), sends HEARTBEAT every 100 ms while some are unacknowledged and resends what an
ACKNACK asks for; reliable input is delivered in order and acknowledged. Garbage, truncated and stray datagrams
are counted (:attr:`XrceClient.counters`), never fatal.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from enum import Enum
from typing import Any

from sitl.xrce.entities import EntityPlan, entity_name
from sitl.xrce.liveness import Liveness, Verdict
from sitl.xrce.samples import SampleError, Samples
from sitl.xrce.timesync import TimeSync
from tiltlink.wire.xrce import MessageHeader, XrceError, decode_message, decode_payload, encode_datagram
from tiltlink.wire.xrce.codec import Payload
from tiltlink.wire.xrce.data_payloads import AckNack, Data, Heartbeat, WriteData
from tiltlink.wire.xrce.entity_payloads import Create
from tiltlink.wire.xrce.message import (
    SESSION_NONE_WITHOUT_KEY,
    STREAM_BEST_EFFORT,
    STREAM_NONE,
    STREAM_RELIABLE,
    Submessage,
)
from tiltlink.wire.xrce.objects import CLIENT_OBJECT
from tiltlink.wire.xrce.session_payloads import (
    STATUS_OK,
    STATUS_OK_MATCHED,
    CreateClient,
    Delete,
    GetInfo,
    Info,
    Status,
    StatusAgent,
    TimestampReply,
)
from tiltlink.wire.xrce.streams import BestEffortInput, BestEffortOutput, ReliableInput, ReliableOutput

__all__ = ["PING_PERIOD", "SESSION_ID", "Phase", "XrceClient"]

SESSION_ID = 0x81
MTU = 508
PING_PERIOD = 2.0
"""[s] between out-of-session pings."""
CONNECT_PERIOD, CONNECT_TRIES = 1.0, 10
CREATE_TIMEOUT = 1.0
"""[s] PX4 waits for the STATUS of one entity batch."""
HISTORY = 4
"""PX4's reliable output history [messages]."""
HEARTBEAT_PERIOD = 0.1
PING_REQUEST = 10
"""The request id of PX4's pings (and its first CREATE)."""


class Phase(Enum):
    PING = "ping"
    CONNECT = "connect"
    PARTICIPANT = "participant"
    SYNC = "time sync"
    ENTITIES = "entities"
    RUNNING = "running"


class XrceClient:
    """One PX4 client (see the module docstring). ``now``: wall time [s]; ``px4_ns``: PX4's clock [ns].

    ``on_sample(topic, fields)`` gets every decoded sample for one of PX4's readers (ROS topic name);
    ``seq_start`` is the first sequence number of the best-effort output stream (near 65535 for a wrap test).
    """

    def __init__(
        self,
        plan: EntityPlan,
        on_sample: Callable[[str, dict[str, Any]], object],
        *,
        client_key: int = 1,
        domain: int = 0,
        seq_start: int = 0,
        converged_samples: int = 500,
        report: Callable[[str], None] | None = None,
    ) -> None:
        self.plan = plan
        self.on_sample = on_sample
        self.client_key = client_key.to_bytes(4, "big")
        self.domain = domain
        self.seq_start = seq_start
        self.converged_samples = converged_samples
        self.counters: dict[str, int] = {}
        self.sessions = 0
        """Sessions established so far."""
        self._report = report or (lambda s: print(s, file=sys.stderr, flush=True))
        self._reported: set[str] = set()
        self.phase = Phase.PING
        self._next_ping = 0.0
        self._connect_tries = 0
        self._reset(0.0)

    # -- state ----------------------------------------------------------------------------------------------
    def _reset(self, now: float) -> None:
        self.rel_out: ReliableOutput[bytes] = ReliableOutput(window=HISTORY)
        self.rel_in: ReliableInput[tuple[Submessage, ...]] = ReliableInput()
        self.be_out = BestEffortOutput(self.seq_start)
        self.be_in = BestEffortInput()
        self.timesync = TimeSync(self.converged_samples)
        self._request = PING_REQUEST
        self._batches: list[list[Payload]] = []
        self._waiting: dict[int, str] = {}
        self._deadline = 0.0
        self.samples = Samples(self.plan)
        self.liveness = Liveness(now)
        self._unacked_since: float | None = None
        self._next_heartbeat = 0.0

    @property
    def running(self) -> bool:
        return self.phase is Phase.RUNNING

    @property
    def offset_us(self) -> int:
        """Agent clock - PX4 clock [us] as time sync estimates it."""
        return self.timesync.offset_ns // 1000

    def count(self, kind: str, detail: str = "") -> None:
        self.counters[kind] = self.counters.get(kind, 0) + 1
        if kind not in self._reported:
            self._reported.add(kind)
            self._report(f"sitl xrce: {kind}{f' ({detail})' if detail else ''}; further ones are counted silently")

    def _next_request(self) -> int:
        self._request = self._request % 0xFFFF + 1
        return self._request

    # -- datagrams out --------------------------------------------------------------------------------------
    def _control(self, *payloads: Payload, session: int = SESSION_ID) -> bytes:
        return encode_datagram(MessageHeader(session, STREAM_NONE, 0), payloads)

    def _reliable(self, payloads: list[Payload], now: float) -> bytes | None:
        if self.rel_out.full:
            return None
        if self.rel_out.in_flight == 0:
            self._unacked_since = now
        return self.rel_out.push(
            lambda seq: encode_datagram(MessageHeader(SESSION_ID, STREAM_RELIABLE, seq), payloads, pad_end=True)
        )

    def _acknack(self) -> bytes:
        first, bitmap = self.rel_in.acknack()
        return self._control(AckNack(first, bitmap, STREAM_RELIABLE))

    # -- time -----------------------------------------------------------------------------------------------
    def poll(self, now: float, px4_ns: int) -> list[bytes]:
        """What is due at ``now``: pings, CREATE_CLIENT, time sync, the next entity batch, HEARTBEAT."""
        out: list[bytes] = []
        if self.phase is Phase.PING:
            if now >= self._next_ping:
                self._next_ping = now + PING_PERIOD
                out.append(self._control(GetInfo(PING_REQUEST), session=SESSION_NONE_WITHOUT_KEY))
            return out
        if self.phase is Phase.CONNECT:
            if now >= self._next_ping:
                if self._connect_tries >= CONNECT_TRIES:
                    self.count("no STATUS_AGENT after 10 CREATE_CLIENTs (pinging again)")
                    self.phase, self._next_ping = Phase.PING, now
                    return self.poll(now, px4_ns)
                out.append(self._create_client(now))
            return out
        if self.phase in (Phase.SYNC, Phase.RUNNING) and self._liveness(now, out):
            return out
        if self.phase in (Phase.PARTICIPANT, Phase.ENTITIES):
            if self._waiting and now >= self._deadline:
                self.count("no STATUS within 1 s for a CREATE (session deleted)", ", ".join(self._waiting.values()))
                return [*out, *self._disconnect(now)]
            self._send_batch(now, out)
        if self.phase in (Phase.SYNC, Phase.ENTITIES, Phase.RUNNING) and self.timesync.due(now):
            out.append(self._control(self.timesync.request(now, px4_ns)))
        hb = self.rel_out.heartbeat()
        if hb is not None and self._unacked_since is not None and now - self._unacked_since >= HEARTBEAT_PERIOD:
            if now >= self._next_heartbeat:
                self._next_heartbeat = now + HEARTBEAT_PERIOD
                out.append(self._control(Heartbeat(hb[0], hb[1], STREAM_RELIABLE)))
        return out

    def _liveness(self, now: float, out: list[bytes]) -> bool:
        """In-session pings; True when the session was just given up."""
        verdict = self.liveness.poll(now)
        if verdict is Verdict.DISCONNECT:
            self.count("no ping response, disconnecting")
            out.extend(self._disconnect(now))
            return True
        if verdict is Verdict.PING:
            out.append(self._control(GetInfo(PING_REQUEST)))
        return False

    def _create_client(self, now: float) -> bytes:
        self._connect_tries += 1
        self._next_ping = now + CONNECT_PERIOD
        return self._control(CreateClient(self.client_key, SESSION_ID, MTU), session=SESSION_NONE_WITHOUT_KEY)

    def _disconnect(self, now: float) -> list[bytes]:
        """DELETE the session (object 0xFFFE) and start pinging again."""
        delete = self._control(Delete(self._next_request(), CLIENT_OBJECT))
        self.phase, self._next_ping = Phase.PING, now
        self._reset(now)
        return [delete, *self.poll(now, 0)]

    # -- entities ---------------------------------------------------------------------------------------------
    def _send_batch(self, now: float, out: list[bytes]) -> None:
        """The next entity batch once the last is answered (and the history has room)."""
        while not self._waiting:
            if not self._batches:
                if self.phase is Phase.PARTICIPANT:
                    self.phase = Phase.SYNC
                else:
                    self.phase = Phase.RUNNING
                    self.liveness.data(now)
                return
            datagram = self._reliable(self._batches[0], now)
            if datagram is None:
                return  # history full: wait for the agent's ACKNACK
            batch = self._batches.pop(0)
            self._waiting = {p.request_id: entity_name(p) for p in batch if isinstance(p, Create)}
            self._deadline = now + CREATE_TIMEOUT
            out.append(datagram)

    # -- datagrams in ---------------------------------------------------------------------------------------
    def receive(self, datagram: bytes, now: float, px4_ns: int) -> list[bytes]:
        """One datagram from the agent; returns the datagrams to send in answer. Never raises."""
        try:
            message = decode_message(datagram)
        except XrceError as exc:
            self.count("garbage datagram", str(exc)[:80])
            return []
        out: list[bytes] = []
        header = message.header
        if header.session_id not in (SESSION_ID, SESSION_NONE_WITHOUT_KEY):
            self.count("datagram for another session", f"{header.session_id:#04x}")
            return out
        if header.stream_id == STREAM_RELIABLE:
            if self.phase in (Phase.PING, Phase.CONNECT):
                self.count("reliable message outside a session")
                return out
            for subs in self.rel_in.receive(header.seq, message.submessages):
                self._handle(subs, header, now, px4_ns, out)
            out.append(self._acknack())
        elif header.stream_id == STREAM_BEST_EFFORT:
            if not self.be_in.accept(header.seq):
                self.count("best-effort message not newer than the last (dropped)", f"seq {header.seq}")
                return out
            self._handle(message.submessages, header, now, px4_ns, out)
        elif header.stream_id == STREAM_NONE:
            self._handle(message.submessages, header, now, px4_ns, out)
        else:
            self.count("message on a stream PX4 does not use", f"{header.stream_id:#04x}")
        if self.phase in (Phase.PARTICIPANT, Phase.ENTITIES):
            self._send_batch(now, out)
        return out

    def _handle(
        self, subs: tuple[Submessage, ...], header: MessageHeader, now: float, px4_ns: int, out: list[bytes]
    ) -> None:
        for sub in subs:
            try:
                payload = decode_payload(sub)
            except XrceError as exc:
                self.count("submessage that could not be decoded", str(exc)[:80])
                continue
            self._on(payload, header, now, px4_ns, out)

    def _on(self, p: Payload, header: MessageHeader, now: float, px4_ns: int, out: list[bytes]) -> None:
        phase = self.phase
        if isinstance(p, Info):
            if phase is Phase.PING and header.session_id == SESSION_NONE_WITHOUT_KEY:
                if p.availability is not None and p.availability >= 1:
                    self.phase, self._connect_tries = Phase.CONNECT, 0
                    out.append(self._create_client(now))
            elif self.liveness.waiting and header.session_id == SESSION_ID:
                if p.implementation_status == 1:
                    self.liveness.answered(now)
                else:
                    self.count("in-session ping answer without implementation status 1 (ignored)")
        elif isinstance(p, StatusAgent):
            if phase is not Phase.CONNECT:
                self.count("STATUS_AGENT outside connecting (ignored)")
            elif header.session_id != SESSION_ID:
                self.count("STATUS_AGENT not stamped with the session id 0x81 (ignored)", f"{header.session_id:#04x}")
            elif p.status == STATUS_OK:
                self._start_session(now, out)
            else:
                self.count("CREATE_CLIENT refused", f"status {p.status:#04x}")
        elif header.session_id != SESSION_ID or phase in (Phase.PING, Phase.CONNECT):
            self.count("session message outside the session (ignored)", type(p).__name__)
        elif isinstance(p, Status):
            self._on_status(p, now, out)
        elif isinstance(p, AckNack):
            if p.stream_id == STREAM_RELIABLE:
                before = self.rel_out.in_flight
                out.extend(self.rel_out.on_acknack(p.first_unacked, p.nack_bitmap))
                if self.rel_out.in_flight < before:
                    self._unacked_since = now if self.rel_out.in_flight else None
        elif isinstance(p, Heartbeat):
            if p.stream_id == STREAM_RELIABLE:
                for subs in self.rel_in.on_heartbeat(p.first_unacked, p.last_unacked):
                    self._handle(subs, header, now, px4_ns, out)
                out.append(self._acknack())
        elif isinstance(p, TimestampReply):
            self.timesync.on_reply(p, px4_ns)
            if phase is Phase.SYNC and self.timesync.converged:
                self.phase = Phase.ENTITIES
                plan = self.plan.batches(self._next_request)
                self._batches = plan.datagrams
                self.samples = Samples(self.plan, plan)
        elif isinstance(p, Data):
            self._on_data(p, header, now)
        else:
            self.count("submessage PX4 does not expect from the agent", type(p).__name__)

    def _start_session(self, now: float, out: list[bytes]) -> None:
        self._reset(now)
        self.sessions += 1
        self.phase = Phase.PARTICIPANT
        self._batches = [[self.plan.participant(self._request, self.domain)]]
        self._send_batch(now, out)

    def _on_status(self, p: Status, now: float, out: list[bytes]) -> None:
        name = self._waiting.pop(p.request_id, None)
        if name is None:
            self.count("STATUS for no waiting request (ignored)", f"request {p.request_id}")
        elif p.status not in (STATUS_OK, STATUS_OK_MATCHED):
            self.count("CREATE refused (session deleted)", f"{name}: status {p.status:#04x}")
            out.extend(self._disconnect(now))

    def _on_data(self, p: Data, header: MessageHeader, now: float) -> None:
        self.liveness.data(now)
        try:
            topic, fields = self.samples.decode(p, header.stream_id == STREAM_RELIABLE)
        except SampleError as exc:
            self.count(*exc.args)
            return
        self.on_sample(topic, fields)

    # -- telemetry ------------------------------------------------------------------------------------------
    def publish(self, topic: str, fields: dict[str, Any], now: float) -> list[bytes]:
        """A sample of ``topic`` (ROS name) as WRITE_DATA on stream 0x01, stamps in the agent's clock; nothing
        before the session runs or while a ping waits. A vehicle_command_ack also answers a service request."""
        if self.phase is not Phase.RUNNING:
            return []
        if self.liveness.waiting:
            self.count("sample not sent while a ping waits (as PX4's client blocks)")
            return []
        try:
            writer, body, sent = self.samples.write(topic, fields, self.timesync)
        except SampleError as exc:
            self.count(*exc.args)
            return []
        header = MessageHeader(SESSION_ID, STREAM_BEST_EFFORT, self.be_out.take())
        out = [encode_datagram(header, [WriteData(self._next_request(), writer, body)], pad_end=True)]
        reply = self.samples.reply(sent) if topic == "/fmu/out/vehicle_command_ack" else None
        if reply is not None:
            datagram = self._reliable([WriteData(self._next_request(), *reply)], now)
            if datagram is None:
                self.count("service reply dropped (reliable history full)")
            else:
                out.append(datagram)
        return out
