"""Sample bodies between PX4's uORB side and DDS-XRCE, pure: the agent's DATA by READ_DATA request id to
(topic, fields), telemetry fields to a WRITE_DATA body with stamps in the agent's clock, and the
vehicle_command service's requests and replies (each body behind a 24-byte sample identity: the writer's
16-byte GUID and an 8-byte sequence number; request VehicleCommand, reply VehicleCommandAck).

Every failure is a :class:`SampleError` whose text is the counter's name; bodies are CDR without the
encapsulation header, in the layouts of the client's PX4 version (sitl.xrce.entities).
"""

from __future__ import annotations

from typing import Any

from sitl.xrce.entities import EntityBatches, EntityPlan
from sitl.xrce.timesync import TimeSync
from tiltlink.wire.cdr import CdrError
from tiltlink.wire.xrce.data_payloads import Data
from tiltlink.wire.xrce.objects import ObjectId

__all__ = ["IDENTITY_SIZE", "SERVICE_TOPIC", "SampleError", "Samples"]

IDENTITY_SIZE = 24
SERVICE_TOPIC = "/fmu/in/vehicle_command"
_STAMPS = ("timestamp", "timestamp_sample")


class SampleError(ValueError):
    """``args[0]``: what to count; ``args[1]``: a detail."""


class Samples:
    """One session's routing: which READ_DATA request id is which reader, and the service requests awaiting
    their ack."""

    def __init__(self, plan: EntityPlan, batches: EntityBatches | None = None) -> None:
        self.plan = plan
        self.reader_requests = dict(batches.reader_requests) if batches else {}
        self.replier_request = batches.replier_request if batches else None
        self.pending: list[tuple[bytes, int]] = []
        """(identity, command) of the service requests not yet answered."""
        self._layouts = {r.topic: r.layout for r in plan.readers}

    def decode(self, p: Data, reliable: bool) -> tuple[str, dict[str, Any]]:
        """(ROS topic, fields) of one of the agent's DATA."""
        replier = self.plan.replier
        if p.request_id == self.replier_request and reliable and replier is not None:
            if len(p.body) < IDENTITY_SIZE:
                raise SampleError("service request shorter than its identity", f"{len(p.body)} bytes")
            try:
                fields = replier.request_layout.decode_body(p.body, IDENTITY_SIZE)
            except CdrError as exc:
                raise SampleError("service request that could not be decoded", str(exc)[:80]) from None
            self.pending.append((p.body[:IDENTITY_SIZE], int(fields["command"])))
            return SERVICE_TOPIC, fields
        topic = self.reader_requests.get(p.request_id)
        if topic is None:
            raise SampleError("DATA for no READ_DATA of this session (dropped)", f"request {p.request_id}")
        try:
            return topic, self._layouts[topic].decode_body(p.body)
        except CdrError as exc:
            raise SampleError(f"DATA that could not be decoded on {topic}", str(exc)[:80]) from None

    def write(self, topic: str, fields: dict[str, Any], timesync: TimeSync) -> tuple[ObjectId, bytes, dict[str, Any]]:
        """(data writer, body, the fields as sent) of a telemetry sample, stamps in the agent's clock."""
        writer = self.plan.writer(topic)
        if writer is None:
            raise SampleError("sample of a topic this client does not publish", topic)
        shifted = dict(fields)
        for stamp in _STAMPS:
            if stamp in shifted:
                shifted[stamp] = timesync.to_agent_us(int(shifted[stamp]))
        try:
            return writer.endpoint_id, writer.layout.encode_body(shifted), shifted
        except CdrError as exc:
            raise SampleError(f"sample that could not be encoded on {topic}", str(exc)[:80]) from None

    def reply(self, ack: dict[str, Any]) -> tuple[ObjectId, bytes] | None:
        """(replier, body) answering the oldest pending service request with ``ack``'s command, if any."""
        replier = self.plan.replier
        match = next((i for i, (_, cmd) in enumerate(self.pending) if cmd == ack.get("command")), None)
        if replier is None or match is None:
            return None
        identity, _ = self.pending.pop(match)
        return replier.object_id, identity + replier.reply_layout.encode_body(ack)
