"""Recording cost at 1 kHz: ``python -m bench.recorder`` prints one JSON object.

A closed-loop demo flight (the hummingbird of Table I, ``step`` scenario, rigid body integrated at the
control rate) runs the work of one bridge cycle: pack and parse the telemetry frames (ATTITUDE_QUATERNION,
LOCAL_POSITION_NED) into `Telemetry`, `Controller.step`, encode the commands, pack the set-point frame. It
runs unpaced (as fast as possible), with `NullRecorder` and with `Recorder`, recording exactly what the bridge
records per cycle (state, reference, errors, control, timing, pose, two MAVLink frames in and one out: 10
messages).

Printed: ``msgs_per_s`` (messages recorded per second of recording work), ``loop_overhead_fraction`` (added
time per cycle / the 1 ms cycle period, with the default encoder: orjson when installed),
``loop_overhead_fraction_stdlib_json`` (the same with the standard-library encoder),
``loop_overhead_fraction_mcap_writer`` (default encoder, the mcap library's own ``Writer``), ``overhead_vs_work``
(added time / the cycle's own work), the per-cycle times [us] and the file size per second of flight.
``recorder_only_us``: the `Recorder`'s own share of ``cycle_recording_us``, its calls replayed with the frames'
records built beforehand (what the link's tap does when it drains: building them is the link's cost).
Times are process CPU time (``time.process_time``: all threads, so the recorder's background flushes count),
best of three interleaved runs, so other processes on a shared machine disturb them little.

The flight is `tiltlink.experiments.synthetic_flight.demo_flight` (the tests record it too). Its frames go
through ``Recorder.log_wire`` one by one; the bridge's own path (the link's tap drained into
``Recorder.log_frames``) is ``python -m bench.recorder_bridge``.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log import NullRecorder
from tiltlink.log.recorder import Recorder


class CallLog:
    """A recorder that keeps its calls, to replay them into a `Recorder` (``recorder_only_us``)."""

    enabled = True

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple[Any, ...]]] = []

    def log_wire(self, *args: Any) -> None:
        self.calls.append(("log_wire", args))

    def cycle(self, *args: Any) -> None:
        self.calls.append(("cycle", args))

    def event(self, *args: Any) -> None:
        self.calls.append(("event", args))


def recorder_only(tmp: str, cycles: int, runs: int = 3) -> float:
    """The best of ``runs`` replays of a demo flight's recorder calls into a `Recorder` [s per cycle]."""
    calls = CallLog()
    demo_flight(calls, cycles=cycles, events=False)  # type: ignore[arg-type]
    best = math.inf
    for i in range(runs):
        t0 = time.process_time()
        with Recorder(Path(tmp) / f"replay{i}.mcap", demo_metadata()) as rec:
            for name, args in calls.calls:
                getattr(rec, name)(*args)
        best = min(best, time.process_time() - t0)
    return best / cycles


def main() -> int:
    cycles = int(os.environ.get("BENCH_CYCLES", "3000"))
    period = 1e-3
    # warm-up (imports, caches)
    demo_flight(NullRecorder(), cycles=200, events=False)
    runs_null: list[float] = []
    runs_rec: dict[str, list[float]] = {"auto": [], "json": [], "mcap-writer": []}
    size = 0
    messages = 0
    encoder = ""
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(3):  # interleaved, best of 3: the machine is shared
            t0 = time.process_time()
            demo_flight(NullRecorder(), cycles=cycles, events=False)
            runs_null.append(time.process_time() - t0)
            for kind, runs in runs_rec.items():
                path = Path(tmp) / f"bench{i}{kind}.mcap"
                t0 = time.process_time()
                options: dict[str, str] = {"writer": "mcap"} if kind == "mcap-writer" else {"encoder": kind}
                with Recorder(path, demo_metadata(), **options) as rec:  # type: ignore[arg-type]
                    demo_flight(rec, cycles=cycles, events=False)
                    messages = rec.messages
                runs.append(time.process_time() - t0)
                if kind == "auto":
                    size = path.stat().st_size
                    encoder = rec.encoder
        replay = recorder_only(tmp, cycles)
    t_null, t_rec = min(runs_null) / cycles, min(runs_rec["auto"]) / cycles
    added = max(0.0, t_rec - t_null)
    added_json = max(0.0, min(runs_rec["json"]) / cycles - t_null)
    added_mcap = max(0.0, min(runs_rec["mcap-writer"]) / cycles - t_null)
    result = {
        "msgs_per_s": (messages / cycles) / added if added > 0 else math.inf,
        "loop_overhead_fraction": added / period,
        "overhead_vs_work": added / t_null,
        "cycle_work_us": t_null * 1e6,
        "cycle_recording_us": added * 1e6,
        "recorder_only_us": replay * 1e6,
        "msgs_per_cycle": messages / cycles,
        "bytes_per_flight_s": size / (cycles * period),
        "cycles": cycles,
        "encoder": encoder,
        "loop_overhead_fraction_stdlib_json": added_json / period,
        "loop_overhead_fraction_mcap_writer": added_mcap / period,
    }
    json.dump(result, sys.stdout)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
