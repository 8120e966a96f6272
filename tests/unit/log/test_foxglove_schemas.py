"""Every channel a flight writes loads in Foxglove / Lichtblick: the schema rules of
`tiltlink.log.schema_rules`, checked on a recorded demo (all fixed channels and every per-message-type frame
channel), on synthetic frame schemas, and the old single-channel frame layout still reviews and replays."""

from __future__ import annotations

from pathlib import Path

import jsonschema
import pytest

from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log import WireRecord
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.log.schema_rules import schema_problems
from tiltlink.log.schemas import TOPICS
from tiltlink.log.wire_schema import frame_schema, type_schema, wire_channel
from tiltlink.log.writer import ChunkedWriter
from tiltlink.review.replay import check_telemetry, replay
from tiltlink.review.summary import summarize

CYCLES = 400


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("fox") / "demo.mcap"
    with Recorder(path, demo_metadata()) as rec:
        demo_flight(rec, cycles=CYCLES, frames_after_cycle=True)
        rec.log_wire("in", 0, WireRecord("zenoh", 0, "/fmu/out/vehicle_odometry", 1, 0, b"\x00", {"q": [1.0, 0.0]}))
    return path


def test_every_recorded_channel_keeps_the_rules(demo: Path) -> None:
    log = read_log(demo)
    assert {"/mavlink/in/ATTITUDE_QUATERNION", "/zenoh/in/fmu/out/vehicle_odometry"} <= set(log.channels)
    for topic, channel in log.channels.items():
        assert channel.schema is not None, topic
        assert schema_problems(channel.schema) == [], topic
        validator = jsonschema.Draft202012Validator(channel.schema)
        for msg in log.messages(topic):  # numeric fields hold numbers: the messages match their schemas
            assert not list(validator.iter_errors(msg)), topic


def test_fixed_schemas_keep_the_rules() -> None:
    for topic, schema in TOPICS.items():
        assert schema_problems(schema) == [], topic
    ref = TOPICS["/tiltlink/reference"]["properties"]
    assert ref["f"] == {"type": "number", "description": ref["f"]["description"]} and ref["has_f"]["type"] == "boolean"


def test_the_rules_catch_what_broke_loading() -> None:
    assert schema_problems({"type": "object", "properties": {"f": {"type": ["number", "null"]}}})
    assert schema_problems({"type": "object", "properties": {"fields": {"type": "object"}}})
    assert schema_problems({"type": "object", "properties": {"a": {"type": "array"}}})
    assert schema_problems({"type": "object", "properties": {"a": {"oneOf": [{"type": "number"}]}}})
    assert schema_problems({"type": "object", "properties": {"a": {"description": "untyped"}}})
    enum = {"title": "foxglove.LogLevel", "oneOf": [{"const": 1}]}  # allowed inside Foxglove's own schemas
    assert schema_problems({"title": "foxglove.Log", "type": "object", "properties": {"level": enum}}) == []


def test_frame_schemas_from_declared_types_and_from_values() -> None:
    assert type_schema("char[50]") == {"type": "string"}
    assert type_schema("uint8_t[16]") == {"type": "array", "items": {"type": "integer"}, "minItems": 16, "maxItems": 16}
    assert type_schema("float32") == {"type": "number"} and type_schema("bool") == {"type": "boolean"}
    fields = {"a": 0, "b": [1, 2], "c": "x", "d": True, "e": [], "f": {"g": 1.5}, "h": None}
    s = frame_schema("zenoh", "/fmu/out/x", fields)  # inferred from the values
    props = s["properties"]["fields"]["properties"]
    assert props["a"] == {"type": "integer"} and props["b"] == {"type": "array", "items": {"type": "integer"}}
    assert props["e"] == {"type": "array", "items": {"type": "number"}} and props["h"] == {"type": "number"}
    assert s["title"] == "zenoh.fmu.out.x" and schema_problems(s) == []
    declared = frame_schema("mavlink", "X", {"q": [1, 0, 0, 0]}, {"q": "float[4]"})  # ints sent for floats
    assert declared["properties"]["fields"]["properties"]["q"]["items"] == {"type": "number"}
    assert wire_channel("zenoh", "out", "/fmu/in/vehicle_command") == "/zenoh/out/fmu/in/vehicle_command"
    with pytest.raises(ValueError, match="direction"):
        wire_channel("mavlink", "up", "X")


def _rewrite_as_single_channel(log_path: Path, out: Path) -> None:
    """The same log in the layout before per-type channels: every frame of a link and direction on one
    /<protocol>/<direction> channel (the envelope is unchanged), in the original file order."""
    log = read_log(log_path)
    with out.open("wb") as f:
        w = ChunkedWriter(f)
        w.start(library="old layout")
        sid_old = w.register_schema("tiltlink.MavlinkFrame", "jsonschema", b'{"type":"object"}')
        ids: dict[str, int] = {}
        for ch in sorted(log.channels.values(), key=lambda c: c.id):
            merged = "/".join(ch.topic.split("/")[:3]) if ch.topic.startswith("/mavlink/") else ch.topic
            if merged not in ids:
                sid = sid_old if merged != ch.topic else w.register_schema(ch.schema_name, "jsonschema", ch.schema_data)
                ids[merged] = w.register_channel(merged, "json", sid)
            ids[ch.topic] = ids[merged]
        for name, data in log.metadata.items():
            w.add_metadata(name, data)
        merged_msgs = sorted((o, t, e) for t, es in log.raw.items() for o, e in zip(log.order[t], es, strict=True))
        for _, topic, (t_ns, data, seq) in merged_msgs:
            w.add_message(ids[topic], t_ns, data, t_ns, seq)
        w.finish()


def test_old_single_channel_logs_still_review_and_replay(demo: Path, tmp_path: Path) -> None:
    old = tmp_path / "old.mcap"
    _rewrite_as_single_channel(demo, old)
    new_log, old_log = read_log(demo), read_log(old)
    assert "/mavlink/in" in old_log.channels and "/mavlink/in/ATTITUDE_QUATERNION" not in old_log.channels
    assert [f.msg for f in old_log.frames("mavlink", "in")] == [f.msg for f in new_log.frames("mavlink", "in")]
    s_new, s_old = summarize(new_log), summarize(old_log)
    assert s_old["mavlink"] == s_new["mavlink"] and s_old["offboard"] == s_new["offboard"]
    assert s_new["mavlink"]["in"]["ATTITUDE_QUATERNION"]["count"] == CYCLES
    for log in (new_log, old_log):
        assert replay(log).ok
        checked, mismatch = check_telemetry(log)
        assert mismatch is None and checked == CYCLES
