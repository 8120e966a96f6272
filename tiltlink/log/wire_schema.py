"""Raw link frames on the log: one channel per message type, with a schema of that type's own fields.

A frame (`tiltlink.wire.record.WireRecord`) is recorded on ``/<protocol>/<direction>/<name>``: MAVLink as
``/mavlink/in/ATTITUDE_QUATERNION``, Zenoh samples (name = the uORB topic) as
``/zenoh/in/fmu/out/vehicle_odometry``. Each channel's schema (`frame_schema`) is the frame envelope
(``t``, ``msgid``, ``name``, ``sysid``, ``compid``, ``raw`` = the exact bytes, base64) and ``fields``, an object
with one property per decoded field, so Foxglove plots ``/mavlink/in/ATTITUDE_QUATERNION.fields.rollspeed``
without a filter. The fields stay under ``fields`` because a message may have a field called ``name`` or ``t``.

Where a field's type comes from: the link's declared types when it gives them (``WireRecord.field_types``,
e.g. ``{"q1": "float", "repr_offset_q": "float[4]", "text": "char[50]"}`` from pymavlink's field list: the log
imports no link library), else the Python type of the first frame's value (``int`` -> integer, ``float`` ->
number, ``bool`` -> boolean, ``str`` -> string, ``list`` -> array of its first item's type). Channels are
registered when their first frame arrives, so a log holds exactly the message types that went over the wire.

Logs written before this layout have one channel per direction (``/mavlink/in``); readers go by topic name
(`tiltlink.log.read.LogFile.frames` merges both layouts).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from tiltlink.log.schemas import JSON_SCHEMA_DIALECT, Schema

#: link protocol -> what one of its frames is (the schema's description)
WIRE_PROTOCOLS: dict[str, str] = {
    "mavlink": "One MAVLink frame as received or sent: the exact bytes and the decoded fields.",
    "zenoh": "One Zenoh sample as received from PX4 or sent to it: the CDR payload and its decoded uORB fields.",
    "xrce": "One uXRCE-DDS sample (WRITE_DATA from PX4, DATA to it): the CDR body and its decoded uORB fields.",
}
WIRE_DIRECTIONS = ("in", "out")

_ARRAY = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\[\s*(\d+)\s*\]\s*$")


def wire_prefix(protocol: str, direction: str) -> str:
    """``/<protocol>/<direction>``: the old single channel of a link's frames, and the prefix of the
    per-type channels. ValueError for an unknown protocol or direction."""
    if direction not in WIRE_DIRECTIONS:
        raise ValueError(f"direction must be 'in' or 'out', got {direction!r}")
    if protocol not in WIRE_PROTOCOLS:
        raise ValueError(f"unknown wire protocol {protocol!r}; expected one of {sorted(WIRE_PROTOCOLS)}")
    return f"/{protocol}/{direction}"


def wire_channel(protocol: str, direction: str, name: str) -> str:
    """The topic of one message type's frames: ``/mavlink/in/ATTITUDE_QUATERNION``,
    ``/zenoh/out/fmu/in/vehicle_command`` (a Zenoh topic's own slashes are kept)."""
    tail = str(name).strip("/") or "unnamed"
    return f"{wire_prefix(protocol, direction)}/{tail}"


def split_wire_topic(topic: str) -> tuple[str, str] | None:
    """(protocol, direction) of a topic that holds frames (old or new layout), else None."""
    parts = topic.split("/", 3)
    if len(parts) >= 3 and parts[0] == "" and parts[1] in WIRE_PROTOCOLS and parts[2] in WIRE_DIRECTIONS:
        return parts[1], parts[2]
    return None


def schema_title(protocol: str, name: str) -> str:
    """``mavlink.ATTITUDE_QUATERNION``, ``zenoh.fmu.out.vehicle_odometry``."""
    return f"{protocol}." + ".".join(p for p in str(name).split("/") if p)


def type_schema(declared: str) -> Schema:
    """The schema of a field of declared type ``declared``: C/MAVLink/uORB names, with ``[N]`` for arrays;
    ``char[N]`` is a string. Unknown names are numbers (every field on these wires is numeric or text)."""
    m = _ARRAY.match(declared)
    base, n = (m.group(1), int(m.group(2))) if m else (declared.strip(), 0)
    base = base.lower()
    if base == "char":  # pymavlink decodes char and char[N] as text
        return {"type": "string"}
    if base in ("bool", "boolean"):
        item: Schema = {"type": "boolean"}
    elif "int" in base or base in ("byte", "octet"):
        item = {"type": "integer"}
    else:  # float, double, float32, float64
        item = {"type": "number"}
    if not n:
        return item
    return {"type": "array", "items": item, "minItems": n, "maxItems": n}


def value_schema(value: Any) -> Schema:
    """The schema inferred from one decoded value (no declared type)."""
    if isinstance(value, bool):
        return {"type": "boolean"}
    if isinstance(value, int):
        return {"type": "integer"}
    if isinstance(value, str | bytes | bytearray):  # bytes are written as base64 text
        return {"type": "string"}
    if isinstance(value, list | tuple):
        return {"type": "array", "items": value_schema(value[0]) if value else {"type": "number"}}
    if isinstance(value, Mapping):
        return {"type": "object", "properties": {str(k): value_schema(v) for k, v in value.items()}}
    return {"type": "number"}  # float, None (a NaN written as null), numpy scalars


def fields_schema(fields: Mapping[str, Any], field_types: Mapping[str, str] | None = None) -> Schema:
    """The ``fields`` object: one property per field, typed from ``field_types`` where given."""
    declared = field_types or {}
    props: dict[str, Schema] = {}
    for key, value in fields.items():
        t = declared.get(key)
        props[str(key)] = type_schema(t) if t else value_schema(value)
    return {"type": "object", "description": "the decoded fields", "properties": props, "required": list(props)}


def frame_schema(
    protocol: str, name: str, fields: Mapping[str, Any], field_types: Mapping[str, str] | None = None
) -> Schema:
    """The schema of ``/<protocol>/<direction>/<name>``: the frame envelope and its typed fields."""
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "title": schema_title(protocol, name),
        "description": f"{WIRE_PROTOCOLS[protocol]} Message {name}.",
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "flight-clock time [s]"},
            "msgid": {"type": "integer", "minimum": 0, "description": "message id (0 for uORB topics)"},
            "name": {"type": "string", "description": "message name or uORB topic"},
            "sysid": {"type": "integer", "minimum": 0, "maximum": 255, "description": "sender's system id"},
            "compid": {"type": "integer", "minimum": 0, "maximum": 255, "description": "sender's component id"},
            "raw": {"type": "string", "contentEncoding": "base64", "description": "the exact frame bytes"},
            "fields": fields_schema(fields, field_types),
        },
        "required": ["t", "msgid", "name", "sysid", "compid", "raw", "fields"],
    }


__all__ = [
    "WIRE_DIRECTIONS",
    "WIRE_PROTOCOLS",
    "fields_schema",
    "frame_schema",
    "schema_title",
    "split_wire_topic",
    "type_schema",
    "value_schema",
    "wire_channel",
    "wire_prefix",
]
