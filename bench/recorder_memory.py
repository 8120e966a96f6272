"""``python -m bench.recorder_memory --minutes 30``: the recorder's memory over a long simulated flight.

`tiltlink.experiments.synthetic_flight.demo_flight` (what the bridge records per cycle: state, reference, errors,
control, timing, pose, the link frames in and out) is fed at ``--rate`` Hz of flight time as fast as the machine goes,
in one-minute pieces whose log time is shifted so the file is one continuous flight; the recorder is flushed
every ``--flush`` seconds of flight time, as the real-time bridge's recorder is (its ``flush_interval_s``,
0.5 s: that, not the chunk size, is what closes most chunks at 250 Hz). After every piece the resident set
size (VmRSS) and, with ``--tracemalloc``, the Python heap are sampled. Prints one JSON object: samples, the
RSS slope after the first ``--warmup`` minutes [MB per hour of flight], the writer's summary bytes held in
memory, the file size and chunk count.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bench.soak import rss_mb, slope_mb_per_hour
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log import CycleRecord, WireRecord
from tiltlink.log.recorder import Recorder


class _Shifted:
    """A FlightRecorder that adds ``offset_ns`` to every log time and flushes every ``flush_cycles`` cycles."""

    enabled = True

    def __init__(self, rec: Recorder, offset_ns: int, flush_cycles: int) -> None:
        self.rec, self.offset_ns, self.flush_cycles, self.n = rec, offset_ns, flush_cycles, 0

    def event(self, t_ns: int, level: str, text: str) -> None:
        self.rec.event(t_ns + self.offset_ns, level, text)

    def cycle(self, cycle: CycleRecord) -> None:
        self.rec.cycle(cycle._replace(t_ns=cycle.t_ns + self.offset_ns))
        self.n += 1
        if self.n % self.flush_cycles == 0:
            self.rec.flush()

    def log_wire(self, direction: str, t_ns: int, record: WireRecord, t_flight_ns: int | None = None) -> None:
        self.rec.log_wire(direction, t_ns + self.offset_ns, record, t_flight_ns)

    def pose(self, t_ns: int, *args: Any) -> None:
        self.rec.pose(t_ns + self.offset_ns, *args)

    def close(self) -> None:  # the protocol's; the real recorder is closed by the caller
        pass

    def __enter__(self) -> _Shifted:
        return self

    def __exit__(self, *exc: object) -> None:
        pass


def summary_bytes_held(rec: Recorder) -> int | None:
    """Bytes of chunk-index summary the lean writer keeps in memory (None for another writer)."""
    held = getattr(rec._writer, "summary_bytes_in_memory", None)
    return held() if callable(held) else None


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.recorder_memory", description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0, help="flight time [min]")
    ap.add_argument("--rate", type=float, default=250.0, help="control rate [Hz]")
    ap.add_argument("--flush", type=float, default=0.5, help="flush period [s of flight time]")
    ap.add_argument("--warmup", type=float, default=2.0, help="minutes left out of the slope")
    ap.add_argument("--writer", choices=("lean", "mcap"), default="lean")
    ap.add_argument("--tracemalloc", action="store_true", help="also sample the Python heap (slower)")
    ap.add_argument("--keep", metavar="PATH", help="keep the log at PATH (default: a temporary file)")
    args = ap.parse_args(argv)
    piece = int(60 * args.rate)
    flush_cycles = max(1, round(args.flush * args.rate))
    samples: list[dict[str, Any]] = []
    if args.tracemalloc:
        tracemalloc.start()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(args.keep) if args.keep else Path(tmp) / "long.mcap"
        t0 = time.monotonic()
        with Recorder(path, demo_metadata("hover"), writer=args.writer) as rec:
            for k in range(round(args.minutes)):
                demo_flight(
                    _Shifted(rec, round(k * 60e9), flush_cycles),  # type: ignore[arg-type]
                    cycles=piece,
                    rate_hz=args.rate,
                    scenario="hover",
                    events=False,
                    frames_after_cycle=True,
                )
                gc.collect()
                sample: dict[str, Any] = {
                    "flight_min": k + 1,
                    "rss_mb": round(rss_mb(os.getpid()) or 0.0, 2),
                    "summary_bytes_in_memory": summary_bytes_held(rec),
                }
                if args.tracemalloc:
                    sample["heap_mb"] = round(tracemalloc.get_traced_memory()[0] / 2**20, 3)
                samples.append(sample)
            messages = rec.messages
        wall = time.monotonic() - t0
        size = path.stat().st_size
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        chunks = len(summary.chunk_indexes) if summary else None
    warm = [s for s in samples if s["flight_min"] > args.warmup]
    ts = [60.0 * s["flight_min"] for s in warm]
    out: dict[str, Any] = {
        "minutes": args.minutes,
        "rate_hz": args.rate,
        "writer": args.writer,
        "messages": messages,
        "file_mb": round(size / 2**20, 2),
        "chunks": chunks,
        "wall_s": round(wall, 1),
        # per hour of flight: the samples are one flight minute apart
        "rss_slope_mb_per_flight_h": slope_mb_per_hour(ts, [s["rss_mb"] for s in warm]),
        "heap_slope_mb_per_flight_h": slope_mb_per_hour(ts, [s["heap_mb"] for s in warm]) if args.tracemalloc else None,
        "samples": samples,
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
