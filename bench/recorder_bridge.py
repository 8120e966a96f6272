"""The bridge's recording path alone, per 1 kHz cycle: ``python -m bench.recorder_bridge`` prints one JSON object.

What `tiltlink.bridge.recording.FlightLog` does on the control thread of a MAVLink flight, without the link's
sockets or the controller: the link's tap (``WireTap`` with the MAVLink ``RecordBuilder``) holds the frames of
one cycle as the link queues them (``RawMessage``s: split and unpacked, as the receive path leaves them), the
bridge drains them twice per cycle (``FlightLog.frames``) and records the cycle (``FlightLog.cycle``). The mix
per cycle is what the SITL's autopilot role sends at 1 kHz (a real-time flight's recorder calls counted,
2026-12-24): ATTITUDE_QUATERNION twice, SET_ATTITUDE_TARGET (out) once, LOCAL_POSITION_NED every 6th cycle,
another type (VFR_HUD) every 10th. The cycles are a demo flight's
(`tiltlink.experiments.synthetic_flight.demo_flight`), their frames filled from its state.

Printed: ``us_per_cycle`` (process CPU time [us] per cycle, all threads: the writer's compression counts; best
of ``--runs`` runs), ``frames_per_cycle``, ``messages_per_cycle``, ``cycles``, the load average. With
``--baseline DIR`` (a checkout of another revision, e.g. ``git archive REV | tar -x -C DIR``) the same is
measured there in a child process, alternated with this tree's runs, and printed as ``baseline``.
``--sleep-us 900`` sleeps after each cycle as a 1 kHz loop sleeps to its next deadline: the recording code then
runs from cold caches as in flight (back to back it stays warm and costs about half).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

FRAMES_EVERY = (("ATTITUDE_QUATERNION", 1), ("SET_ATTITUDE_TARGET", 1), ("LOCAL_POSITION_NED", 6), ("VFR_HUD", 10))


class TapLink:
    """A ``WireSource`` holding a ``WireTap`` that the bench fills (as the MAVLink link's transport does)."""

    def __init__(self) -> None:
        from tiltlink.link.mavlink.records import RecordBuilder
        from tiltlink.link.wire_tap import WireTap

        self.tap = WireTap(RecordBuilder().record)

    def record_wire(self) -> None:
        pass

    def drain_records(self) -> list[Any]:
        return self.tap.drain()

    @property
    def wire_dropped(self) -> int:
        return self.tap.dropped


def flight_frames(cycles: int) -> tuple[list[Any], list[list[tuple[str, Any]]]]:
    """A demo flight's cycle records and, per cycle, its frames as the link's tap gets them (direction, item)."""
    from bench.recorder import CallLog
    from tiltlink.experiments.synthetic_flight import demo_flight
    from tiltlink.wire.mavlink import mavlink
    from tiltlink.wire.mavlink_framing import FrameParser, RawMessage

    calls = CallLog()
    demo_flight(calls, cycles=cycles, events=False)  # type: ignore[arg-type]
    records = [args[0] for name, args in calls.calls if name == "cycle"]
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    parser = FrameParser()
    per_cycle: list[list[tuple[str, Any]]] = []
    for k, c in enumerate(records):
        s, out = c.state, c.out
        t_ms = int(s.t * 1e3)
        msgs: list[tuple[str, Any]] = []
        att = mavlink.MAVLink_attitude_quaternion_message(t_ms, *s.q, *s.w, [0.0] * 4)
        rates = out.rates_sp or (0.0, 0.0, 0.0)
        sat = mavlink.MAVLink_set_attitude_target_message(t_ms, 1, 1, 0, list(out.q_d), *rates, 0.5)
        msgs.append(("in", att.pack(mav)))
        if k % 6 == 0:
            msgs.append(("in", mavlink.MAVLink_local_position_ned_message(t_ms, *s.p, *s.v).pack(mav)))
        if k % 10 == 0:
            msgs.append(("in", mavlink.MAVLink_vfr_hud_message(0.1, 0.1, 90, 50, s.p[2], s.v[2]).pack(mav)))
        msgs.append(("in", att.pack(mav)))
        msgs.append(("out", sat.pack(gcs)))
        items = []
        for direction, raw in msgs:
            ((frame, msg_id, sysid, compid),) = parser.feed(raw)
            items.append((direction, RawMessage(parser, frame, msg_id, sysid, compid)))
        per_cycle.append(items)
    return records, per_cycle


def run_once(
    records: list[Any], per_cycle: list[list[tuple[str, Any]]], tmp: str, sleep_s: float = 0.0
) -> tuple[float, int]:
    """Process CPU time [s] of recording the flight through ``FlightLog``, sleeping ``sleep_s`` after each cycle
    as the loop does until its next deadline; messages written."""
    from tiltlink.bridge.recording import FlightLog
    from tiltlink.experiments.synthetic_flight import demo_metadata
    from tiltlink.log.recorder import Recorder

    link = TapLink()
    clock = [0]
    t0 = time.process_time()
    with Recorder(Path(tmp) / "bridge.mcap", demo_metadata()) as rec:
        log = FlightLog(rec, lambda: clock[0], False, 1e-3)  # type: ignore[arg-type]
        add = link.tap.add
        for c, items in zip(records, per_cycle, strict=True):
            clock[0] = c.t_ns
            half = len(items) // 2
            for direction, item in items[:half]:
                add(direction, item)
            log.frames(link)  # a drain after a poll between deadlines
            for direction, item in items[half:]:
                add(direction, item)
            now = time.monotonic()
            log.cycle(c.state, c.ref, c.out, c.phase, c.cmds, False, now, 1e-4, now, c.measured)
            log.frames(link)  # the drain after the set point is out
            if sleep_s:
                time.sleep(sleep_s)
        messages = rec.messages
    return time.process_time() - t0, messages


def measure(cycles: int, runs: int, sleep_s: float = 0.0) -> dict[str, Any]:
    records, per_cycle = flight_frames(cycles)
    best, messages = math.inf, 0
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(runs):
            dt, messages = run_once(records, per_cycle, tmp, sleep_s)
            best = min(best, dt)
    n = len(records)
    return {
        "us_per_cycle": round(best / n * 1e6, 2),
        "frames_per_cycle": round(sum(len(i) for i in per_cycle) / n, 2),
        "messages_per_cycle": round(messages / n, 2),
        "cycles": n,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=3000)
    ap.add_argument("--runs", type=int, default=3, help="runs per round; the best counts")
    ap.add_argument("--rounds", type=int, default=3, help="alternations with --baseline")
    ap.add_argument("--baseline", help="a checkout of another revision to measure in the same run")
    ap.add_argument(
        "--sleep-us",
        type=float,
        default=0.0,
        help="sleep after each cycle, as the loop does until its next deadline (0: back to back)",
    )
    ap.add_argument("--one", action="store_true", help=argparse.SUPPRESS)  # a child: this tree, one round
    args = ap.parse_args()
    if args.one or not args.baseline:
        result = measure(args.cycles, args.runs, args.sleep_us * 1e-6)
        result["load"] = os.getloadavg()[0]
        print(json.dumps(result))
        return 0
    here = Path(__file__).resolve().parent.parent
    out: dict[str, list[dict[str, Any]]] = {"this": [], "baseline": []}
    for _ in range(args.rounds):
        for key, root in (("baseline", Path(args.baseline).resolve()), ("this", here)):
            cmd = [
                sys.executable,
                __file__,
                "--one",
                f"--cycles={args.cycles}",
                f"--runs={args.runs}",
                f"--sleep-us={args.sleep_us}",
            ]
            env = {**os.environ, "PYTHONPATH": str(root)}  # this script, the rest (tiltlink, bench) from root
            res = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, check=True)
            out[key].append(json.loads(res.stdout))
    summary = {key: {"us_per_cycle_best": min(r["us_per_cycle"] for r in rs), "runs": rs} for key, rs in out.items()}
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
