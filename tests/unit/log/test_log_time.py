"""Log time: Unix wall-clock time in real-time flights (Foxglove shows the date; PX4's ULog lines up), the
flight clock in lockstep; the messages' ``t`` is the flight clock in both, so replay still matches cycles."""

from __future__ import annotations

import time

import pytest

from tiltlink.bridge.recording import LOG_TIME, FlightLog
from tiltlink.log import CycleRecord
from tiltlink.wire.record import WireEvent, WireRecord


class Capture:
    """Keeps the times a FlightRecorder is called with."""

    enabled = True

    def __init__(self) -> None:
        self.calls: list[tuple[str, int, int | None]] = []

    def log_frames(
        self, events: list[WireEvent], log_shift_ns: int, flight_shift_ns: int, at_ns: int | None = None
    ) -> None:
        for e in events:  # the times FlightRecorder.log_frames says each frame is logged at
            if at_ns is None:
                self.calls.append(("wire", e.t_ns + log_shift_ns, max(0, e.t_ns + flight_shift_ns)))
            else:
                self.calls.append(("wire", at_ns, at_ns))

    def cycle(self, cycle: CycleRecord) -> None:
        self.calls.append(("cycle", cycle.t_ns, cycle.t_flight_ns))


class QueuedFrames:
    """A link that queued frames (``WireSource``): one received 2 ms ago, and ``dropped`` it could not queue."""

    def __init__(self, dropped: int = 0) -> None:
        self.events = [WireEvent("in", time.monotonic_ns() - 2_000_000, WireRecord("mavlink", 0, "X", 1, 1, b"", {}))]
        self.wire_dropped = dropped

    def record_wire(self) -> None:
        pass

    def drain_records(self) -> list[WireEvent]:
        out, self.events = self.events, []
        return out


@pytest.mark.parametrize("lockstep", [False, True])
def test_flight_log_stamps_log_time_and_flight_clock(lockstep: bool) -> None:
    rec = Capture()
    log = FlightLog(rec, lambda: 7_000_000_000, lockstep, 0.004)  # type: ignore[arg-type]
    before = time.time_ns()
    log.frames(QueuedFrames())
    log.cycle(None, None, None, "hover", (), False, time.monotonic(), 1e-4, time.monotonic())  # type: ignore[arg-type]
    after = time.time_ns()
    assert [c[0] for c in rec.calls] == ["wire", "cycle"]
    (_, wire_log, wire_flight), (_, cycle_log, cycle_flight) = rec.calls
    assert cycle_flight == 7_000_000_000  # the messages' t: the flight clock
    assert (cycle_log == cycle_flight) if lockstep else (before <= cycle_log <= after)  # MCAP log time
    if lockstep:  # the peer's clock has no monotonic counterpart: the frame is logged at the flight clock now
        assert wire_log == wire_flight == 7_000_000_000
    else:  # the frame's own time, 2 ms before now, on both clocks (a second of slack for a loaded machine)
        assert 2_000_000 <= 7_000_000_000 - wire_flight < 1_000_000_000
        assert 1_000_000 <= before - wire_log < 1_000_000_000
    assert log.log_time == LOG_TIME[lockstep] == ("flight_clock" if lockstep else "unix")


def test_frames_the_link_could_not_queue_are_said_once() -> None:
    rec = Capture()
    said: list[str] = []
    rec.event = lambda t_ns, level, text: said.append(f"{level} {text}")  # type: ignore[attr-defined]
    log = FlightLog(rec, lambda: 0, True, 0.004)  # type: ignore[arg-type]
    link = QueuedFrames(dropped=3)
    log.frames(link)
    log.frames(link)
    assert said == ["WARN 3 frames not recorded: the link's queue was full"]
