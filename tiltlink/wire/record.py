"""One frame as it went over a link, link-neutral: what a link produces and the flight log records.

A `WireRecord` holds the exact bytes (``raw``) and the fields as the link's codec decoded them; it is recorded on
``/<protocol>/<direction>/<name>`` (``/mavlink/in/ATTITUDE_QUATERNION``, ``/zenoh/out/fmu/in/vehicle_command``;
see ``tiltlink.log.wire_schema``). A `WireEvent` is one record with its direction and the time the link saw it.
Both are plain values: the link builds them, the log writes them, neither knows the other.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple


class WireRecord(NamedTuple):
    """One frame as it went over a link (``raw``) and as the link's codec decoded it (``fields``)."""

    protocol: str  # "mavlink", "zenoh", "xrce": a key of tiltlink.log.wire_schema.WIRE_PROTOCOLS
    msgid: int  # message id (0 for uORB topics)
    name: str  # message name or uORB topic, e.g. "HIL_ACTUATOR_CONTROLS", "/fmu/out/vehicle_odometry"
    sysid: int  # sender's system id
    compid: int  # sender's component id
    raw: bytes  # the exact frame bytes (MAVLink: without a signature block)
    fields: dict[str, Any]  # decoded fields (JSON values)
    #: declared type of each field ("float", "uint8_t[4]", "char[50]"), or None: typed from the values
    field_types: Mapping[str, str] | None = None


class WireEvent(NamedTuple):
    """A `WireRecord` with its direction and when the link received or sent it."""

    direction: str  # "in" (received) or "out" (sent)
    t_ns: int  # the link's monotonic clock [ns] when the frame went over the wire
    record: WireRecord


__all__ = ["WireEvent", "WireRecord"]
