"""`Recorder.log_frames` (a link's drain in one call: the bridge's path) writes what `Recorder.log_wire` writes
frame by frame: the same channels, messages, log times, sequences and time ranges, in real time (each frame at
its own time on both clocks, the flight clock clamped at 0) and in lockstep (every frame at one time)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from tiltlink.experiments.synthetic_flight import demo_metadata
from tiltlink.log.recorder import Recorder
from tiltlink.wire.record import WireEvent, WireRecord

ATT = WireRecord("mavlink", 31, "ATTITUDE_QUATERNION", 1, 1, b"\xfd\x20att", {"q1": 1.0, "rollspeed": 0.25},
                 {"q1": "float", "rollspeed": "float"})  # fmt: skip
EVENTS = [  # two drains of a link's tap: (t_ns on the link's clock, frames)
    [
        WireEvent("in", 1_000, ATT),
        WireEvent("in", 2_000, ATT._replace(fields={"q1": float("nan"), "rollspeed": 0.5})),  # NaN as null
        WireEvent(
            "out",
            2_500,
            WireRecord(
                "mavlink",
                82,
                "SET_ATTITUDE_TARGET",
                255,
                190,
                b"\xfd\x27sp",
                {"q": [1.0, 0.0, 0.0, 0.0], "thrust": 0.5},
            ),
        ),
    ],
    [
        WireEvent("in", 3_000, ATT._replace(sysid=2)),  # another sender: its own envelope
        WireEvent(
            "in",
            4_000,
            WireRecord(
                "zenoh",
                0,
                "/fmu/out/vehicle_odometry",
                1,
                0,
                b"\x00\x01",
                {"q": np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), "b": b"\x01"},
            ),
        ),
        WireEvent("in", 5_000, ATT),
    ],
]
LOG_SHIFT, FLIGHT_SHIFT = 1_700_000_000_000_000_000, -2_000  # the first frame's flight clock is clamped to 0


def read(path: Path) -> tuple[list[tuple[str, int, int, bytes]], tuple[int, int, dict[int, int]]]:
    with path.open("rb") as f:
        reader = make_reader(f)
        messages = [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        stats = reader.get_summary().statistics  # type: ignore[union-attr]
    return messages, (stats.message_start_time, stats.message_end_time, stats.channel_message_counts)


def record(path: Path, batched: bool, at_ns: int | None, **options: Any) -> None:
    with Recorder(path, demo_metadata(), **options) as rec:
        for drain in EVENTS:
            if batched:
                rec.log_frames(drain, LOG_SHIFT, FLIGHT_SHIFT, at_ns)
                continue
            for direction, t_ns, record in drain:
                if at_ns is None:
                    rec.log_wire(direction, t_ns + LOG_SHIFT, record, max(0, t_ns + FLIGHT_SHIFT))
                else:
                    rec.log_wire(direction, at_ns, record, at_ns)


@pytest.mark.parametrize("at_ns", [None, 7_000_000_000])
@pytest.mark.parametrize("options", [{}, {"encoder": "json"}, {"writer": "mcap"}])
def test_log_frames_writes_what_log_wire_writes_frame_by_frame(
    tmp_path: Path, at_ns: int | None, options: dict[str, Any]
) -> None:
    record(tmp_path / "each.mcap", False, at_ns, **options)
    record(tmp_path / "batch.mcap", True, at_ns, **options)
    (each, each_stats), (batch, batch_stats) = read(tmp_path / "each.mcap"), read(tmp_path / "batch.mcap")
    assert len(each) == sum(map(len, EVENTS)) and batch == each and batch_stats == each_stats
    first = next(data for topic, _, _, data in batch if topic == "/mavlink/in/ATTITUDE_QUATERNION")
    assert first.startswith(b'{"t":0.0,' if at_ns is None else b'{"t":7.0,')


def test_nothing_is_written_for_an_empty_drain_or_after_close(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "x.mcap", demo_metadata())
    rec.log_frames([], 0, 0)
    assert rec.messages == 0
    rec.log_frames(EVENTS[0], 0, 0)
    assert rec.messages == 3
    rec.close()
    rec.log_frames(EVENTS[1], 0, 0)
    assert rec.messages == 3
