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
    assert rec.messages == 0  # held with the cycles (batch_cycles) until the batch, a flush or close
    rec.flush()
    assert rec.messages == 3
    rec.close()
    rec.log_frames(EVENTS[1], 0, 0)
    assert rec.messages == 3


class _Cycles:
    """A recorder stub that keeps the demo flight's CycleRecords."""

    enabled = True

    def __init__(self) -> None:
        self.cycles: list[Any] = []

    def cycle(self, c: Any) -> None:
        self.cycles.append(c)

    def event(self, *_: Any) -> None: ...

    def log_wire(self, *_: Any) -> None: ...


def test_held_cycles_and_drains_are_written_in_call_order(tmp_path: Path) -> None:
    """Held for batches of 3 cycles or written one by one: the same messages in the same order in the file; an
    event among them writes what is held first, and close writes the rest."""
    from tiltlink.experiments.synthetic_flight import demo_flight

    stub = _Cycles()
    demo_flight(stub, cycles=7, events=False)  # type: ignore[arg-type]
    written = {}
    for batch in (1, 3):
        path = tmp_path / f"b{batch}.mcap"
        rec = Recorder(path, demo_metadata(), batch_cycles=batch)
        for k, c in enumerate(stub.cycles):
            rec.cycle(c)
            rec.log_frames(EVENTS[k % len(EVENTS)], 0, 0)
            if k == 4:
                rec.event(c.t_ns, "INFO", "between")
        held = rec.messages
        rec.close()
        with open(path, "rb") as f:
            written[batch] = [
                (ch.topic, m.log_time, m.data) for _, ch, m in make_reader(f).iter_messages(log_time_order=False)
            ]
        assert held == (len(written[batch]) if batch == 1 else 52)  # batch 3: the last two cycles and drains held
    assert written[1] == written[3]
    assert sum(topic == "/events" for topic, _, _ in written[3]) == 1


def test_cycles_held_by_an_idle_loop_reach_the_file(tmp_path: Path) -> None:
    """The loop holds two cycles of a batch of 8 and goes idle (waiting for telemetry): the keeper writes them
    once they wait longer than the flush interval, so a kill then loses no more than without holding."""
    import time

    from tiltlink.experiments.synthetic_flight import demo_flight

    stub = _Cycles()
    demo_flight(stub, cycles=2, events=False)  # type: ignore[arg-type]
    rec = Recorder(tmp_path / "idle.mcap", demo_metadata(), flush_interval_s=0.05)
    try:
        for c in stub.cycles:
            rec.cycle(c)
        assert rec.messages == 0
        deadline = time.monotonic() + 10.0
        while rec.messages == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        written = rec.messages
    finally:
        rec.close()
    assert written > 0
    assert rec.messages == written  # all of it: close found nothing more held
