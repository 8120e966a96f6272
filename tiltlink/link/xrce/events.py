"""What one agent session reports to the layer above (``session.AgentSession``): plain values, one per happening."""

from __future__ import annotations

from dataclasses import dataclass

from tiltlink.wire.xrce.objects import ObjectId


@dataclass(frozen=True, slots=True)
class ClientConnected:
    """CREATE_CLIENT accepted (again, after a reconnect: the entities follow anew)."""

    client_key: bytes
    session_id: int
    mtu: int


@dataclass(frozen=True, slots=True)
class EntityCreated:
    """A CREATE answered OK. ``name``: the topic name (topic, data writer / reader: their topic's), the
    participant's name or the service name; ``type_name``: the topic's (or service request) type, if known."""

    object_id: ObjectId
    kind: int
    name: str | None
    type_name: str | None


@dataclass(frozen=True, slots=True)
class ReaderReady:
    """PX4 asked for samples of ``topic`` (READ_DATA): ``AgentSession.publish(topic, ...)`` now reaches it."""

    topic: str
    reader_id: ObjectId
    request_id: int
    stream_id: int


@dataclass(frozen=True, slots=True)
class SampleReceived:
    """One sample PX4 published on ``topic`` (a replier's reply: its reply topic), body without encapsulation."""

    topic: str
    body: bytes


@dataclass(frozen=True, slots=True)
class ClientDisconnected:
    """PX4 deleted its session (after about 6 s without ping answers it does so, then pings again)."""

    client_key: bytes


SessionEvent = ClientConnected | EntityCreated | ReaderReady | SampleReceived | ClientDisconnected
