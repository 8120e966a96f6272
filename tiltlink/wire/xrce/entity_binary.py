"""Binary entity descriptions carried in CREATE (representation format 3), as eProsima's client serializes them:
each blob is CDR in a buffer of its own (alignment from the blob's start), fields in this order:

- participant: optional domain reference, optional QoS profile reference;
- topic: topic name, optional type reference, optional type name (PX4: ``rt/<ns>/fmu/out/<topic>[_vN]`` and
  ``px4_msgs::msg::dds_::<Message>_``);
- publisher / subscriber: optional name, optional QoS (optional partitions, optional group data);
- data writer / reader: topic id, optional endpoint QoS (flags, optional history depth, deadline, lifespan,
  user data), then writer: optional ownership strength; reader: optional time-based filter, content filter;
- requester / replier: service name, request type, reply type, optional request and reply topic names.
"""

from __future__ import annotations

from dataclasses import dataclass

from tiltlink.wire.xrce.cursor import Reader, Writer
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.objects import ObjectId

QOS_RELIABLE = 0x01
QOS_KEEP_LAST = 0x02
QOS_OWNERSHIP_EXCLUSIVE = 0x04
QOS_TRANSIENT_LOCAL = 0x08
QOS_TRANSIENT = 0x10
QOS_PERSISTENT = 0x20


def _reader(blob: bytes) -> Reader:
    return Reader(blob, little=True)  # eProsima's client writes blobs in machine order: little endian on PX4


@dataclass(frozen=True, slots=True)
class ParticipantBinary:
    domain_reference: str | None = None
    qos_profile_reference: str | None = None

    @classmethod
    def decode(cls, blob: bytes) -> ParticipantBinary:
        r = _reader(blob)
        return cls(r.optional_string("domain reference"), r.optional_string("QoS profile reference"))

    def encode(self) -> bytes:
        w = Writer()
        w.optional_string(self.domain_reference)
        w.optional_string(self.qos_profile_reference)
        return w.bytes()


@dataclass(frozen=True, slots=True)
class TopicBinary:
    topic_name: str
    type_name: str | None = None
    type_reference: str | None = None

    @classmethod
    def decode(cls, blob: bytes) -> TopicBinary:
        r = _reader(blob)
        name = r.string("topic name")
        reference = r.optional_string("type reference")
        return cls(name, r.optional_string("type name"), reference)

    def encode(self) -> bytes:
        w = Writer()
        w.string(self.topic_name)
        w.optional_string(self.type_reference)
        w.optional_string(self.type_name)
        return w.bytes()


@dataclass(frozen=True, slots=True)
class GroupBinary:
    """A publisher or subscriber: PX4 sends neither name nor QoS."""

    name: str | None = None
    partitions: tuple[str, ...] | None = None
    group_data: bytes | None = None
    has_qos: bool = False

    @classmethod
    def decode(cls, blob: bytes) -> GroupBinary:
        r = _reader(blob)
        name = r.optional_string("name")
        if not r.boolean("QoS present"):
            return cls(name)
        partitions = None
        if r.boolean("partitions present"):
            count = r.u32("partition count")
            if count > r.remaining:
                raise XrceError(f"partition count {count} larger than the blob")
            partitions = tuple(r.string("partition") for _ in range(count))
        group_data = r.octets("group data") if r.boolean("group data present") else None
        return cls(name, partitions, group_data, True)

    def encode(self) -> bytes:
        w = Writer()
        w.optional_string(self.name)
        qos = self.has_qos or self.partitions is not None or self.group_data is not None
        w.boolean(qos)
        if qos:
            w.boolean(self.partitions is not None)
            if self.partitions is not None:
                w.u32(len(self.partitions))
                for p in self.partitions:
                    w.string(p)
            w.boolean(self.group_data is not None)
            if self.group_data is not None:
                w.octets(self.group_data)
        return w.bytes()


@dataclass(frozen=True, slots=True)
class EndpointQos:
    flags: int = 0
    history_depth: int | None = None
    deadline_ms: int | None = None
    lifespan_ms: int | None = None
    user_data: bytes | None = None

    @property
    def reliable(self) -> bool:
        return bool(self.flags & QOS_RELIABLE)

    @classmethod
    def decode(cls, r: Reader) -> EndpointQos:
        flags = r.u16("QoS flags")
        depth = r.u16("history depth") if r.boolean("history depth present") else None
        deadline = r.u32("deadline") if r.boolean("deadline present") else None
        lifespan = r.u32("lifespan") if r.boolean("lifespan present") else None
        user_data = r.octets("user data") if r.boolean("user data present") else None
        return cls(flags, depth, deadline, lifespan, user_data)

    def encode(self, w: Writer) -> None:
        w.u16(self.flags)
        for value, put in ((self.history_depth, w.u16), (self.deadline_ms, w.u32), (self.lifespan_ms, w.u32)):
            w.boolean(value is not None)
            if value is not None:
                put(value)
        w.boolean(self.user_data is not None)
        if self.user_data is not None:
            w.octets(self.user_data)


@dataclass(frozen=True, slots=True)
class EndpointBinary:
    """A data writer (``ownership_strength``) or data reader (``time_filter_ms``, ``content_filter``); which one
    is the CREATE's kind, passed as ``reader``."""

    topic_id: ObjectId
    qos: EndpointQos | None = None
    ownership_strength: int | None = None
    time_filter_ms: int | None = None
    content_filter: str | None = None

    @classmethod
    def decode(cls, blob: bytes, reader: bool) -> EndpointBinary:
        r = _reader(blob)
        topic = ObjectId.from_bytes(r.take(2, "topic id"))
        if not r.boolean("QoS present"):
            return cls(topic)
        qos = EndpointQos.decode(r)
        if not reader:
            strength = r.u64("ownership strength") if r.boolean("ownership strength present") else None
            return cls(topic, qos, ownership_strength=strength)
        time_filter = r.u64("time-based filter") if r.boolean("time-based filter present") else None
        return cls(topic, qos, None, time_filter, r.optional_string("content filter"))

    def encode(self, reader: bool) -> bytes:
        w = Writer()
        w.raw(self.topic_id.to_bytes())
        w.boolean(self.qos is not None)
        if self.qos is not None:
            self.qos.encode(w)
            first = self.time_filter_ms if reader else self.ownership_strength
            w.boolean(first is not None)
            if first is not None:
                w.u64(first)
            if reader:
                w.optional_string(self.content_filter)
        return w.bytes()


@dataclass(frozen=True, slots=True)
class ServiceBinary:
    """A requester or replier (PX4 v1.15+: the ``vehicle_command`` replier)."""

    service_name: str
    request_type: str
    reply_type: str
    request_topic: str | None = None
    reply_topic: str | None = None

    @classmethod
    def decode(cls, blob: bytes) -> ServiceBinary:
        r = _reader(blob)
        name, request_type, reply_type = r.string("service name"), r.string("request type"), r.string("reply type")
        return cls(name, request_type, reply_type, r.optional_string("request topic"), r.optional_string("reply topic"))

    def encode(self) -> bytes:
        w = Writer()
        w.string(self.service_name)
        w.string(self.request_type)
        w.string(self.reply_type)
        w.optional_string(self.request_topic)
        w.optional_string(self.reply_topic)
        return w.bytes()
