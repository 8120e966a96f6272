"""JSON schemas of every fixed channel in a tiltlink MCAP recording (raw link frames: `tiltlink.log.wire_schema`).

Every channel is JSON-encoded (MCAP message encoding ``json``) and carries a JSON Schema (draft 2020-12, MCAP
schema encoding ``jsonschema``). Four channels use Foxglove's well-known schemas so that Foxglove's 3D panel
shows the vehicle, where it should be and the path it should follow without setup: ``foxglove.FrameTransform``
(``/tf``: world -> base_link), ``foxglove.PoseInFrame`` (``/setpoint``: the reference position with the desired
attitude), ``foxglove.PosesInFrame`` (``/reference/path``: a decimated trail of the reference) and
``foxglove.Log`` (``/events``). Their definitions follow the structure published in the foxglove-sdk repository
(``schemas/jsonschema``), without the optional lineage fields.

Foxglove and Lichtblick turn a channel's JSON Schema into a message definition, and some shapes make the whole
channel fail to load; every schema here keeps to the rules `tiltlink.log.schema_rules` checks: one ``type`` per
field (an absent value is said by a boolean beside it, e.g. ``has_f``), every object has ``properties``, every
array ``items`` of one type, no ``oneOf``/``anyOf``/``patternProperties`` outside the ``foxglove.*`` schemas.

Units: time ``t`` in seconds of the flight clock [s]; positions [m]; velocities [m/s]; accelerations [m/s²];
angles [deg] where the field name says so, otherwise [rad]; rates [rad/s]; thrusts [N]; torques [N m].
Frames are the paper's: inertial x north, y west, z up; body x forward, y left, z up. Quaternions are
(q0, q1, q2, q3) = Hamilton (w, x, y, z), body -> world.
"""

from __future__ import annotations

import json
from typing import Any

JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"

Schema = dict[str, Any]


def _num(description: str = "") -> Schema:
    return {"type": "number", "description": description} if description else {"type": "number"}


def _vec(n: int | None, description: str) -> Schema:
    schema: Schema = {"type": "array", "items": {"type": "number"}, "description": description}
    if n is not None:
        schema["minItems"] = n
        schema["maxItems"] = n
    return schema


def _obj(title: str, description: str, props: dict[str, Schema], optional: dict[str, Schema] | None = None):
    all_props = dict(props)
    all_props.update(optional or {})
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "title": title,
        "description": description,
        "type": "object",
        "properties": all_props,
        "required": list(props),
    }


_T = _num("flight-clock time [s]")

STATE = _obj(
    "tiltlink.State",
    "State estimate used by the controller (paper frames).",
    {
        "t": _T,
        "p": _vec(3, "position, inertial NWU [m]"),
        "v": _vec(3, "velocity, inertial NWU [m/s]"),
        "q": _vec(4, "attitude quaternion (w, x, y, z), body FLU -> inertial NWU"),
        "w": _vec(3, "angular velocity, body FLU [rad/s]"),
    },
    {
        "t_control": _num("the state's time as the controller saw it [s] (from arming; its position integral's clock)"),
        "p_meas": _vec(3, "the position sample when p is it brought forward to the attitude's time [m]"),
        "v_meas": _vec(3, "the velocity sample when v is it brought forward to the attitude's time [m/s]"),
    },
)

REFERENCE = _obj(
    "tiltlink.Reference",
    "Reference tracked this cycle: position-level reference and the attitude reference actually tracked.",
    {
        "t": _T,
        "phase": {"type": "string", "description": "mission phase: takeoff, scenario, land, done"},
        "p": _vec(3, "reference position [m]"),
        "v": _vec(3, "reference velocity [m/s]"),
        "a": _vec(3, "reference acceleration [m/s^2]"),
        "yaw": _num("reference yaw [rad]"),
        "q_d": _vec(4, "desired attitude quaternion (w, x, y, z)"),
        "w_d": _vec(3, "desired angular velocity, desired frame [rad/s]"),
        "dw_d": _vec(3, "desired angular acceleration, desired frame [rad/s^2]"),
    },
    {
        "yaw_rate": _num("reference yaw rate [rad/s]"),
        "override": {"type": "boolean", "description": "attitude-level reference (q_d, w_d, dw_d given)"},
        "f": _num("collective thrust of an attitude-level reference [N]; 0 when has_f is false"),
        "has_f": {"type": "boolean", "description": "the attitude-level reference gives its thrust f"},
    },
)

ERRORS = _obj(
    "tiltlink.Errors",
    "Tracking errors: reduced-attitude and yaw error angles (paper eq. 18-19) and position error.",
    {
        "t": _T,
        "red_deg": _num("reduced-attitude (tilt) error angle [deg]"),
        "yaw_deg": _num("yaw error angle [deg]"),
        "pos": _vec(3, "position error p_ref - p [m]"),
        "pos_norm": _num("norm of the position error [m]"),
    },
)

CONTROL = _obj(
    "tiltlink.Control",
    "Desired and applied virtual input (f, tau_x, tau_y, tau_z), rotor thrusts, commands and allocation flags.",
    {
        "t": _T,
        "v_des": _vec(4, "desired virtual input (f [N], tau_x, tau_y, tau_z [N m]) before allocation"),
        "v_applied": _vec(4, "applied virtual input after allocation (f [N], tau [N m])"),
        "u": _vec(None, "rotor thrusts [N], config rotor order"),
        "commands": _vec(None, "commands as sent to the autopilot (normalized, output-mode specific)"),
        "tilt_limited": {"type": "boolean", "description": "allocation constrained roll/pitch torque"},
        "thrust_limited": {"type": "boolean", "description": "allocation constrained collective thrust"},
        "yaw_limited": {"type": "boolean", "description": "allocation constrained yaw torque"},
    },
    {"rates_sp": _vec(3, "body-rate set point, body FLU [rad/s]")},
)

TIMING = _obj(
    "tiltlink.Timing",
    "Control-loop timing.",
    {
        "t": _T,
        "period_s": _num("time since the previous cycle [s]"),
        "compute_s": _num("time spent computing this cycle [s]"),
        "telemetry_age_s": _num("age of the newest telemetry used [s]"),
        "late": {"type": "boolean", "description": "the cycle missed its deadline"},
    },
)


def _time_schema(description: str) -> Schema:
    return {
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
        },
        "required": ["sec", "nsec"],
    }


def _xyz(title: str, description: str, with_w: bool = False) -> Schema:
    keys = ("x", "y", "z", "w") if with_w else ("x", "y", "z")
    return {
        "title": title,
        "description": description,
        "type": "object",
        "properties": {k: {"type": "number"} for k in keys},
        "required": list(keys),
    }


FRAME_TRANSFORM = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "foxglove.FrameTransform",
    "description": "A transform between two reference frames in 3D space (child pose within parent).",
    "type": "object",
    "properties": {
        "timestamp": _time_schema("Timestamp of transform"),
        "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
        "child_frame_id": {"type": "string", "description": "Name of the child frame"},
        "translation": _xyz("foxglove.Vector3", "Position of the child frame's origin in the parent frame"),
        "rotation": _xyz("foxglove.Quaternion", "Orientation of the child frame in the parent frame", True),
    },
    "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
}


def _pose(description: str) -> Schema:
    return {
        "title": "foxglove.Pose",
        "description": description,
        "type": "object",
        "properties": {
            "position": _xyz("foxglove.Vector3", "Point denoting position in 3D space"),
            "orientation": _xyz("foxglove.Quaternion", "Quaternion denoting orientation", True),
        },
        "required": ["position", "orientation"],
    }


POSE_IN_FRAME = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _time_schema("Timestamp of pose"),
        "frame_id": {"type": "string", "description": "Frame of reference for pose position and orientation"},
        "pose": _pose("Pose in 3D space"),
    },
    "required": ["timestamp", "frame_id", "pose"],
}

POSES_IN_FRAME = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "foxglove.PosesInFrame",
    "description": "An array of timestamped poses for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": _time_schema("Timestamp of pose"),
        "frame_id": {"type": "string", "description": "Frame of reference for pose position and orientation"},
        "poses": {"type": "array", "items": _pose("Pose in 3D space"), "description": "Poses in 3D space"},
    },
    "required": ["timestamp", "frame_id", "poses"],
}

LOG_LEVELS: dict[str, int] = {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARN": 3, "WARNING": 3, "ERROR": 4, "FATAL": 5}
LEVEL_NAMES: dict[int, str] = {0: "UNKNOWN", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "FATAL"}

LOG = {
    "$schema": JSON_SCHEMA_DIALECT,
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": _time_schema("Timestamp of log message"),
        "level": {
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [
                {"title": title, "const": value}
                for value, title in enumerate(("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"))
            ],
        },
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}

#: topic -> schema; the schema's title is the MCAP schema name. The order is the channel order in the file.
TOPICS: dict[str, Schema] = {
    "/tiltlink/state": STATE,
    "/tiltlink/reference": REFERENCE,
    "/tiltlink/errors": ERRORS,
    "/tiltlink/control": CONTROL,
    "/tiltlink/timing": TIMING,
    "/tf": FRAME_TRANSFORM,
    "/setpoint": POSE_IN_FRAME,
    "/reference/path": POSES_IN_FRAME,
    "/events": LOG,
}


def schema_name(topic: str) -> str:
    """MCAP schema name of a topic (e.g. ``foxglove.FrameTransform``)."""
    return str(TOPICS[topic]["title"])


def schema_bytes(schema: Schema) -> bytes:
    """The schema as stored in the MCAP Schema record (UTF-8 JSON)."""
    return json.dumps(schema, separators=(",", ":")).encode()
