"""The DDS entities PX4's uXRCE-DDS client creates, with PX4's names, numbers and order, per PX4 version.

PX4 (``uxrce_dds_client``, topics from its ``dds_topics.yaml``) creates, after its participant:

1. one reader per ``/fmu/in`` subscription: TOPIC + SUBSCRIBER + DATAREADER in one reliable message, object
   number 0x800 + the index in its list, each followed by a READ_DATA (preferred stream 0x01, unlimited samples)
   that travels in front of the next CREATE;
2. one writer per ``/fmu/out`` publication: TOPIC + PUBLISHER + DATAWRITER, numbered from the uORB id;
3. from v1.15 on, a REPLIER for the ``vehicle_command`` service (number 0x800), whose READ_DATA names the
   reliable stream.

Names: ``rt/<namespace>/fmu/{in,out}/<topic>[_vN]`` (tiltlink.wire.uorb.names: instance 0 has no namespace,
instance N ``px4_N``; ``_vN`` from v1.16 for messages with a version), types ``px4_msgs::msg::dds_::<Message>_``;
the participant is XML ``<dds><participant><rtps><name>px4_N/px4_micro_xrce_dds</name>...`` (instance 0:
``/px4_micro_xrce_dds``). This SITL bridges the subset it acts on, in PX4's relative order; the uORB ids of
the writers are those of the PX4 main build seen on the wire where it showed them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from tiltlink.wire import uorb
from tiltlink.wire.cdr import Layout
from tiltlink.wire.uorb.names import dds_topic_name
from tiltlink.wire.uorb.topics import BRIDGED_TOPICS
from tiltlink.wire.xrce.codec import Payload
from tiltlink.wire.xrce.data_payloads import DeliveryControl, ReadData
from tiltlink.wire.xrce.entity_binary import (
    QOS_KEEP_LAST,
    QOS_TRANSIENT_LOCAL,
    EndpointBinary,
    EndpointQos,
    GroupBinary,
    ServiceBinary,
    TopicBinary,
)
from tiltlink.wire.xrce.entity_payloads import Create, Representation, RepresentationFormat
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.message import STREAM_BEST_EFFORT, STREAM_RELIABLE
from tiltlink.wire.xrce.objects import ObjectId, ObjectKind

__all__ = [
    "PARTICIPANT",
    "PX4_VERSIONS",
    "READERS",
    "REPLIER",
    "WRITERS",
    "Endpoint",
    "EntityBatches",
    "EntityPlan",
    "Replier",
    "entity_name",
    "plan",
]

PX4_VERSIONS = tuple(v for v in uorb.PX4_VERSIONS)
"""The PX4 versions whose client this SITL can play (the layouts tiltlink.wire.uorb carries)."""
READERS = (
    "/fmu/in/offboard_control_mode",
    "/fmu/in/vehicle_rates_setpoint",
    "/fmu/in/vehicle_command",
    "/fmu/in/vehicle_thrust_setpoint",
    "/fmu/in/vehicle_torque_setpoint",
    "/fmu/in/actuator_motors",
)
"""PX4's subscriptions this SITL bridges, in the order of PX4's list."""
WRITERS = {
    "/fmu/out/battery_status": 0x01C,
    "/fmu/out/sensor_combined": 0x0C9,
    "/fmu/out/vehicle_attitude": 0x10E,
    "/fmu/out/vehicle_command_ack": 0x112,
    "/fmu/out/vehicle_control_mode": 0x113,
    "/fmu/out/vehicle_global_position": 0x116,
    "/fmu/out/vehicle_gps_position": 0x117,
    "/fmu/out/vehicle_land_detected": 0x118,
    "/fmu/out/vehicle_local_position": 0x11D,
    "/fmu/out/vehicle_odometry": 0x121,
    "/fmu/out/vehicle_status": 0x126,
}
"""PX4's publications this SITL bridges, with their object numbers, in the order of those numbers (the uORB ids).

The numbers of vehicle_attitude, _command_ack, _land_detected, _local_position, _odometry and _status are
those PX4 main showed on the wire. The others were not seen there: their numbers follow the uORB ids'
alphabetical order, but the values are this SITL's. tiltlink reads none of those, but PX4 sends them
(sensor_combined at 99 Hz, vehicle_global_position at 50 Hz), so this client sends them too and the agent has to
drop their datagrams."""
PARTICIPANT = ObjectId(0x001, ObjectKind.PARTICIPANT)
REPLIER = ObjectId(0x800, ObjectKind.REPLIER)
SERVICE_SINCE = "v1.15"
"""The first PX4 version with the vehicle_command service (a REPLIER)."""
_READER_QOS = EndpointQos(QOS_KEEP_LAST, history_depth=4)  # best effort, keep last 4, volatile
_WRITER_QOS = EndpointQos(QOS_KEEP_LAST | QOS_TRANSIENT_LOCAL)


@dataclass(frozen=True)
class Endpoint:
    """One bridged topic: a reader (PX4 subscribes) or a writer (PX4 publishes)."""

    topic: str
    """ROS name, ``/fmu/in/actuator_motors``."""
    dds_name: str
    """``rt/px4_3/fmu/in/actuator_motors``."""
    message: str
    layout: Layout
    number: int
    """The object number of its TOPIC, SUBSCRIBER/PUBLISHER and DATAREADER/DATAWRITER."""

    @property
    def reader(self) -> bool:
        return "/fmu/in/" in self.topic

    @property
    def endpoint_id(self) -> ObjectId:
        """The DATAREADER or DATAWRITER."""
        return ObjectId(self.number, ObjectKind.DATAREADER if self.reader else ObjectKind.DATAWRITER)

    def creates(self, next_request: Callable[[], int]) -> list[Create]:
        """TOPIC, SUBSCRIBER/PUBLISHER, DATAREADER/DATAWRITER, each with the next request id."""
        topic = ObjectId(self.number, ObjectKind.TOPIC)
        group = ObjectId(self.number, ObjectKind.SUBSCRIBER if self.reader else ObjectKind.PUBLISHER)
        blob = TopicBinary(self.dds_name, type_name=f"px4_msgs::msg::dds_::{self.message}_").encode()
        endpoint = EndpointBinary(topic, _READER_QOS if self.reader else _WRITER_QOS).encode(self.reader)
        return [
            _create(next_request(), topic, blob, PARTICIPANT),
            _create(next_request(), group, GroupBinary().encode(), PARTICIPANT),
            _create(next_request(), self.endpoint_id, endpoint, group),
        ]


@dataclass(frozen=True)
class Replier:
    """The vehicle_command service (v1.15+): requests are VehicleCommand, replies VehicleCommandAck, each behind
    a 24-byte sample identity."""

    namespace: str
    request_layout: Layout
    reply_layout: Layout
    object_id: ObjectId = REPLIER

    def create(self, request: int) -> Create:
        ns = f"{self.namespace}/" if self.namespace else ""
        blob = ServiceBinary(
            "vehicle_command", "px4_msgs::srv::dds_::VehicleCommand_Request_",
            "px4_msgs::srv::dds_::VehicleCommand_Response_", f"rq/{ns}fmu/vehicle_commandRequest",
            f"rr/{ns}fmu/vehicle_commandReply",
        ).encode()  # fmt: skip
        return _create(request, self.object_id, blob, PARTICIPANT)


@dataclass(frozen=True)
class EntityPlan:
    """Everything one PX4 instance of one version creates, in order."""

    px4_version: str
    namespace: str
    participant_xml: str
    readers: tuple[Endpoint, ...]
    writers: tuple[Endpoint, ...]
    replier: Replier | None

    def participant(self, request: int, domain: int = 0) -> Create:
        rep = Representation(RepresentationFormat.XML, self.participant_xml)
        return Create(request, PARTICIPANT, ObjectKind.PARTICIPANT, rep, None, domain)

    def writer(self, topic: str) -> Endpoint | None:
        return next((w for w in self.writers if w.topic == topic), None)

    def batches(self, next_request: Callable[[], int]) -> EntityBatches:
        """The entity datagrams in PX4's order: each reader's READ_DATA in front of the next CREATE, the last
        one (and the replier's, on the reliable stream) in a datagram of its own after the last CREATE."""
        out: list[list[Payload]] = []
        requests: dict[int, str] = {}
        carry: list[Payload] = []
        for reader in self.readers:
            out.append([*carry, *reader.creates(next_request)])
            read = ReadData(next_request(), reader.endpoint_id, STREAM_BEST_EFFORT, delivery_control=DeliveryControl())
            requests[read.request_id] = reader.topic
            carry = [read]
        for writer in self.writers:
            out.append([*carry, *writer.creates(next_request)])
            carry = []
        replier_request = None
        if self.replier is not None:
            out.append([*carry, self.replier.create(next_request())])
            read = ReadData(next_request(), self.replier.object_id, STREAM_RELIABLE, delivery_control=DeliveryControl())
            replier_request = read.request_id
            carry = [read]
        if carry:
            out.append(carry)
        return EntityBatches(out, requests, replier_request)


@dataclass(frozen=True)
class EntityBatches:
    """What :meth:`EntityPlan.batches` lays out: one datagram's payloads each, and the READ_DATA request ids."""

    datagrams: list[list[Payload]]
    reader_requests: dict[int, str]
    """READ_DATA request id -> the reader's ROS topic (the agent's DATA carries it)."""
    replier_request: int | None


def _create(request: int, object_id: ObjectId, blob: bytes, parent: ObjectId) -> Create:
    return Create(request, object_id, object_id.kind, Representation(RepresentationFormat.BINARY, blob), parent)


def _endpoint(topic: str, number: int, px4_version: str, namespace: str) -> Endpoint:
    message = BRIDGED_TOPICS[topic].message
    version = uorb.message_version(message, px4_version)
    return Endpoint(
        topic, dds_topic_name(topic, version, namespace), message, uorb.layout(message, px4_version), number
    )


def plan(px4_version: str, instance: int = 0, namespace: str | None = None) -> EntityPlan:
    """PX4 ``px4_version``'s entities for SITL ``instance`` (namespace ``px4_<instance>``, none for 0, unless
    ``namespace`` is given as PX4_UXRCE_DDS_NS)."""
    if px4_version not in PX4_VERSIONS:
        raise ValueError(f"unknown PX4 version {px4_version!r} (known: {', '.join(PX4_VERSIONS)})")
    ns = (f"px4_{instance}" if instance else "") if namespace is None else namespace.strip("/")
    xml = f"<dds><participant><rtps><name>{ns}/px4_micro_xrce_dds</name></rtps></participant></dds>"
    readers = tuple(_endpoint(t, 0x800 + i, px4_version, ns) for i, t in enumerate(READERS))
    writers = tuple(_endpoint(t, n, px4_version, ns) for t, n in WRITERS.items())
    replier = None
    if PX4_VERSIONS.index(px4_version) >= PX4_VERSIONS.index(SERVICE_SINCE):
        replier = Replier(ns, uorb.layout("VehicleCommand", px4_version), uorb.layout("VehicleCommandAck", px4_version))
    return EntityPlan(px4_version, ns, xml, readers, writers, replier)


def entity_name(create: Create) -> str:
    """A CREATE's topic name (TOPIC in binary) or its object id, for messages."""
    blob = create.representation.blob
    if blob is not None and create.kind == ObjectKind.TOPIC:
        try:
            return TopicBinary.decode(blob).topic_name
        except XrceError:
            pass
    return str(create.object_id)
