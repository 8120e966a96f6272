"""The recorder's hand-built encoding (a cycle's messages in one batch, the set-point pose encoded once, a frame's
envelope encoded once per type and sender) writes the same log as one dict per message through a JSON encoder:
a scripted flight and odd frames (NaN, bytes, numpy values, a clock origin), channel by channel, message by
message, with the same log times and contiguous sequences, for both encoders."""

from __future__ import annotations

import base64
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.cycle import CycleRecord, record_cycle
from tiltlink.log.encode import finite, stamp
from tiltlink.log.recorder import Recorder
from tiltlink.log.schemas import LOG_LEVELS
from tiltlink.log.trail import ReferenceTrail
from tiltlink.log.wire_schema import wire_channel
from tiltlink.wire.record import WireRecord

CYCLES = 1200  # 1.2 s at 1 kHz: three /reference/path messages

ODD_FRAMES = [  # (direction, t_ns, record, t_flight_ns)
    ("in", 2_000_000_000, WireRecord("zenoh", 0, "/fmu/out/vehicle_odometry", 1, 0, b"\x00\x01abc",
                                     {"q": [1.0, float("nan"), 0.0, 0.0], "timestamp": 5, "ok": True}), 7),
    ("in", 2_000_000_001, WireRecord("zenoh", 0, "/fmu/out/vehicle_odometry", 1, 0, b"\x00\x01abd",
                                     {"q": [1.0, 0.5, 0.0, 0.0], "timestamp": 6, "ok": False}), None),
    ("in", 2_000_000_002, WireRecord("mavlink", 253, "STATUSTEXT", 1, 1, b"\xfd\x00",
                                     {"severity": 6, "text": 'say "hi"'}, {"severity": "uint8_t", "text": "char[50]"}),
     None),
    ("in", 2_000_000_003, WireRecord("xrce", 0, "/fmu/out/x", 1, 0, b"", {"b": b"\x01\x02", "inf": float("inf")}),
     None),
    ("in", 2_000_000_004, WireRecord("zenoh", 0, "/fmu/out/vehicle_odometry", 2, 0, b"\xff",
                                     {"q": np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), "timestamp": np.int64(7),
                                      "ok": True}), None),
    ("out", 2_100_000_000, WireRecord("mavlink", 0, "HEARTBEAT", 255, 190, b"\xfd\x09", {"type": 6}), None),
]  # fmt: skip
ORIGIN_NS = 1_000_000_000  # the clock origin set before the frames


class DictLog:
    """The reference: every message as one dict, as the recorder built them before it encoded by hand."""

    enabled = True

    def __init__(self) -> None:
        self.messages: dict[str, list[tuple[int, Any]]] = defaultdict(list)
        self.trail: ReferenceTrail[dict[str, Any]] = ReferenceTrail()
        self.clock_origin_ns = 0

    def log(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        self.messages[topic].append((t_ns, msg))

    def pose(self, t_ns: int, p: Any, q: Any, q_d: Any, p_ref: Any = None) -> None:
        ts = stamp(t_ns)
        tf = {"timestamp": ts, "parent_frame_id": "world", "child_frame_id": "base_link",
              "translation": {"x": p[0], "y": p[1], "z": p[2]},
              "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}}  # fmt: skip
        self.log("/tf", t_ns, tf)
        r = p if p_ref is None else p_ref
        pose = {"position": {"x": r[0], "y": r[1], "z": r[2]},
                "orientation": {"x": q_d[1], "y": q_d[2], "z": q_d[3], "w": q_d[0]}}  # fmt: skip
        self.log("/setpoint", t_ns, {"timestamp": ts, "frame_id": "world", "pose": pose})
        trail = self.trail.add(t_ns, pose)
        if trail is not None:
            self.log("/reference/path", t_ns, {"timestamp": ts, "frame_id": "world", "poses": trail})

    def cycle(self, cycle: CycleRecord) -> None:
        record_cycle(self, cycle)

    def log_wire(self, direction: str, t_ns: int, record: WireRecord, t_flight_ns: int | None = None) -> None:
        protocol, msgid, name, sysid, compid, raw, fields, _ = record
        t = (t_ns - self.clock_origin_ns if t_flight_ns is None else t_flight_ns) * 1e-9
        msg = {"t": t, "msgid": msgid, "name": name, "sysid": sysid, "compid": compid,
               "raw": base64.b64encode(raw).decode("ascii"), "fields": fields}  # fmt: skip
        self.log(wire_channel(protocol, direction, name), t_ns, msg)

    def event(self, t_ns: int, level: str, text: str) -> None:
        msg = {"timestamp": stamp(t_ns), "level": LOG_LEVELS[level], "message": text, "name": "tiltlink", "file": "",
               "line": 0}  # fmt: skip
        self.log("/events", t_ns, msg)


def fly(rec: Any) -> None:
    demo_flight(rec, cycles=CYCLES, events=True, frames_after_cycle=True)
    for direction, t_ns, record, t_flight_ns in ODD_FRAMES[:-1]:
        rec.log_wire(direction, t_ns, record, t_flight_ns)
    rec.event(2_000_000_005, "WARN", "a warning")
    rec.clock_origin_ns = ORIGIN_NS
    direction, t_ns, record, t_flight_ns = ODD_FRAMES[-1]
    rec.log_wire(direction, t_ns, record, t_flight_ns)


def as_json(value: Any) -> Any:
    """What a JSON reader gets back from ``value``: tuples as lists, NaN as null, bytes as base64, numpy plain."""
    return json.loads(json.dumps(finite(value)))


@pytest.mark.parametrize("encoder", ["auto", "json"])
def test_the_log_equals_one_dict_per_message_channel_by_channel(tmp_path: Path, encoder: str) -> None:
    expected = DictLog()
    fly(expected)
    path = tmp_path / f"{encoder}.mcap"
    with Recorder(path, demo_metadata(), encoder=encoder) as rec:
        fly(rec)
    got: dict[str, list[tuple[int, int, Any]]] = defaultdict(list)
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            assert message.publish_time == message.log_time
            got[channel.topic].append((message.log_time, message.sequence, json.loads(message.data)))
    assert set(got) == set(expected.messages)
    for topic, messages in expected.messages.items():
        assert [s for _, s, _ in got[topic]] == list(range(1, len(messages) + 1)), topic  # none lost or repeated
        assert [t for t, _, _ in got[topic]] == [t for t, _ in messages], topic
        for k, ((_, _, data), (_, msg)) in enumerate(zip(got[topic], messages, strict=True)):
            assert data == as_json(msg), (topic, k)
    assert (
        len(got["/reference/path"]) == 3 and len(got["/reference/path"][-1][2]["poses"]) == 11
    )  # 0.1 s apart up to 1 s
    odometry = [m for _, _, m in got["/zenoh/in/fmu/out/vehicle_odometry"]]
    assert odometry[0]["fields"]["q"][1] is None and odometry[0]["t"] == 7 * 1e-9  # NaN as null; t_flight_ns given
    assert odometry[2]["fields"]["q"] == [1.0, 0.0, 0.0, 0.0] and odometry[2]["sysid"] == 2  # numpy; another sender
    heartbeat = got["/mavlink/out/HEARTBEAT"][0][2]
    assert heartbeat["t"] == pytest.approx(1.1) and base64.b64decode(heartbeat["raw"]) == b"\xfd\x09"
