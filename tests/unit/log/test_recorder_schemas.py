"""The recorder's JSON schemas: every recorded message validates, the schemas are valid JSON Schema and reject what
they forbid, pose and events use Foxglove's layouts, non-finite values are written as null and floats exactly."""

from __future__ import annotations

import struct
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.harness.schema_check import validate
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.log.schemas import FRAME_TRANSFORM, LOG, POSE_IN_FRAME, TOPICS

CYCLES = 600


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    path = tmp_path_factory.mktemp("rec") / "demo.mcap"
    with Recorder(path, demo_metadata()) as rec:
        info = demo_flight(rec, cycles=CYCLES)
    return path, info


def test_schemas_validate_every_recorded_message(demo_log: tuple[Path, dict]) -> None:
    path, _ = demo_log
    log = read_log(path)
    checked = 0
    for topic, channel in log.channels.items():
        assert channel.encoding == "json" and channel.schema_encoding == "jsonschema"
        assert channel.schema is not None and channel.schema_name == channel.schema["title"]
        validator = jsonschema.Draft202012Validator(channel.schema)
        for msg in log.messages(topic):
            errors = validate(msg, validator)
            assert not errors, (topic, errors[:3])
            checked += 1
    assert checked == log.message_count > 10 * CYCLES
    schema = log.channels["/mavlink/in/ATTITUDE_QUATERNION"].schema
    assert schema is not None and schema["title"] == "mavlink.ATTITUDE_QUATERNION"
    fields = schema["properties"]["fields"]["properties"]  # pymavlink's field list, with the declared types
    assert list(fields) == [
        "time_boot_ms",
        "q1",
        "q2",
        "q3",
        "q4",
        "rollspeed",
        "pitchspeed",
        "yawspeed",
        "repr_offset_q",
    ]
    assert fields["time_boot_ms"] == {"type": "integer"} and fields["q1"] == {"type": "number"}
    assert fields["repr_offset_q"] == {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4}
    assert log.channels["/tf"].schema_name == "foxglove.FrameTransform"
    assert log.channels["/setpoint"].schema_name == "foxglove.PoseInFrame"
    assert log.channels["/events"].schema_name == "foxglove.Log"


def test_schemas_are_valid_json_schemas() -> None:
    for topic, schema in TOPICS.items():
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema", topic
        jsonschema.Draft202012Validator.check_schema(schema)


def test_validator_rejects_what_the_schemas_forbid() -> None:
    good = {"t": 0.0, "p": [0, 0, 0], "v": [0, 0, 0], "q": [1, 0, 0, 0], "w": [0, 0, 0]}
    assert validate(good, TOPICS["/tiltlink/state"]) == []
    assert validate({**good, "q": [1, 0, 0]}, TOPICS["/tiltlink/state"])  # wrong length
    assert validate({**good, "t": None}, TOPICS["/tiltlink/state"])  # null where a number is due
    assert validate({k: v for k, v in good.items() if k != "w"}, TOPICS["/tiltlink/state"])  # missing
    log = {"timestamp": {"sec": 1, "nsec": 2}, "level": 2, "message": "x", "name": "n", "file": "", "line": 0}
    assert validate(log, LOG) == []
    assert validate({**log, "level": 7}, LOG)  # not a LogLevel
    assert validate({**log, "timestamp": {"sec": 1, "nsec": 10**9}}, LOG)
    ft = {
        "timestamp": {"sec": 0, "nsec": 0},
        "parent_frame_id": "world",
        "child_frame_id": "base_link",
        "translation": {"x": 0, "y": 0, "z": 0},
        "rotation": {"x": 0, "y": 0, "z": 0, "w": 1},
    }
    assert validate(ft, FRAME_TRANSFORM) == []
    assert validate({**ft, "rotation": {"x": 0, "y": 0, "z": 0}}, FRAME_TRANSFORM)
    assert validate({"timestamp": ft["timestamp"], "frame_id": "world"}, POSE_IN_FRAME)


def test_pose_and_events_use_foxglove_layouts(tmp_path: Path) -> None:
    path = tmp_path / "pose.mcap"
    with Recorder(path, {"scenario": "unit"}) as rec:
        rec.pose(1_500_000_000, (1.0, 2.0, 3.0), (0.5, 0.5, 0.5, 0.5), (1.0, 0.0, 0.0, 0.0))
        rec.event(2_000_000_001, "WARN", "offboard lost")
    log = read_log(path)
    (tf,) = log.messages("/tf")
    assert tf["timestamp"] == {"sec": 1, "nsec": 500_000_000}
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "base_link")
    assert tf["translation"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    assert tf["rotation"] == {"x": 0.5, "y": 0.5, "z": 0.5, "w": 0.5}  # (w, x, y, z) -> {x, y, z, w}
    (sp,) = log.messages("/setpoint")
    assert sp["frame_id"] == "world" and sp["pose"]["orientation"]["w"] == 1.0
    (ev,) = log.messages("/events")
    assert ev["level"] == 3 and ev["message"] == "offboard lost"
    assert ev["timestamp"] == {"sec": 2, "nsec": 1}


def test_non_finite_values_are_written_as_null_and_floats_exactly(tmp_path: Path) -> None:
    path = tmp_path / "nan.mcap"
    x = 0.1 + 0.2
    for encoder in ("json", "auto"):
        with Recorder(path, {}, encoder=encoder) as rec:
            rec.log(
                "/tiltlink/errors",
                0,
                {"t": x, "red_deg": float("nan"), "yaw_deg": 1e-300, "pos": [0, 0, 0], "pos_norm": float("inf")},
            )
            rec.log(
                "/tiltlink/state",
                0,
                {
                    "t": np.float64(x),
                    "p": np.array([1.0, 2.0, x]),
                    "v": [0, 0, 0],
                    "q": (1.0, 0.0, 0.0, 0.0),
                    "w": np.array([np.nan, 0.0, 0.0]),
                },
            )
        log = read_log(path)
        (m,) = log.messages("/tiltlink/errors")
        assert m["t"] == x and m["yaw_deg"] == 1e-300  # bit for bit
        assert m["red_deg"] is None and m["pos_norm"] is None
        (s,) = log.messages("/tiltlink/state")  # numpy values are written as plain JSON numbers
        assert s["t"] == x and s["p"] == [1.0, 2.0, x] and s["w"] == [None, 0.0, 0.0]


@settings(max_examples=40, deadline=None)
@given(
    xs=st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=13, max_size=13),
    encoder=st.sampled_from(["json", "auto"]),
)
def test_every_finite_float_reads_back_bit_for_bit(
    tmp_path_factory: pytest.TempPathFactory, xs: list[float], encoder: str
) -> None:
    """Replay depends on it: what the recorder writes is exactly what the controller saw."""
    path = tmp_path_factory.mktemp("floats") / "f.mcap"
    msg = {"t": xs[0], "p": xs[1:4], "v": xs[4:7], "q": xs[7:11], "w": [xs[11], xs[12], -0.0]}
    with Recorder(path, {}, encoder=encoder) as rec:
        rec.log("/tiltlink/state", 1, msg)
    (back,) = read_log(path).messages("/tiltlink/state")
    for key in ("p", "v", "q", "w"):
        assert [struct.pack("<d", x) for x in back[key]] == [struct.pack("<d", x) for x in msg[key]]
    assert struct.pack("<d", back["t"]) == struct.pack("<d", xs[0])
