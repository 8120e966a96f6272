"""Closed-loop speed of the bridge with the built-in SITL ``sim`` role (``motors`` output, 1 kHz control).

    python -m bench.closed_loop [--rate 1000] [--lockstep-duration 5] [--realtime-duration 3] [--record] [--live]
    python -m bench.closed_loop --ab 10 [--record] [--realtime-duration 5]

Prints one JSON object:

- ``lockstep_realtime_factor``: simulated flight time / wall time for bridge + SITL in lockstep (target >= 10);
- ``latency_us_p50`` / ``latency_us_p99``: in real time, from the bridge receiving a telemetry datagram to its
  setpoint leaving the socket [us] (targets <= 50 / <= 300);
- ``deadline_miss_fraction``: in real time, the fraction of telemetry samples that did not get their own
  setpoint within one control period (answered late, or superseded before being answered) (target < 0.005);
- ``latency_to_send_call_us_p50/p99``: the same latency up to the moment the finished frame is handed to
  ``send()``; the difference is the send syscall itself, which on loopback TCP includes waking the SITL process;

plus the details (compute time of ``Controller.step``, cycle counts, the SITL command lines). Recording is off
unless ``--record``, so the numbers are the loop's own. ``--live`` records and serves the live view as
``tiltlink run --live`` does (`tiltlink.log.live.LiveServer` on a free port), with a Foxglove-protocol client
(``tiltlink.log.live_client``, its own process, as Foxglove would be) subscribed to every channel; compare it with
``--record`` alone for what the live view costs the loop (``live.client_messages``: what the client received).

``--ab N`` measures that cost in one run: N pairs of real-time flights, live view off then on (ABAB), off
recording too with ``--record`` (the live view's own cost) or not (recording + live view); prints each pair's p99
and late fraction, the ratios p99 on / off, their median, and the load average before and after (other work on
the machine moves p99 between flights more than the live view does: the median of the pairs is the figure).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess
from tiltlink.link.factory import make_link

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "hummingbird.toml"


def fly(
    rate: float,
    duration: float,
    realtime: bool,
    record: bool,
    busy_poll: bool = False,
    live: bool = False,
    client_nice: int = 0,
) -> tuple[dict[str, Any], Any, list[str]]:
    argv = ["sim", "--config", str(CONFIG), "--port", "0", "--rate", f"{rate:g}", "--max-wall", "120"]
    if realtime:
        argv.append("--realtime")
    cfg = load_config(CONFIG)
    rec = None
    mirror = None
    view_cpu = float("nan")
    client: subprocess.Popen[str] | None = None
    if record or live:
        from tiltlink.log.recorder import Recorder

        if live:
            from tiltlink.log.live import LiveServer

            mirror = LiveServer(port=0)
            client_argv = [sys.executable, "-m", "tiltlink.log.live_client", mirror.url, "--seconds", "600"]
            env = {**os.environ, "PYTHONPATH": str(ROOT)}
            client = subprocess.Popen(client_argv, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True,
                                      preexec_fn=(lambda: os.nice(client_nice)) if client_nice else None)  # fmt: skip
            time.sleep(1.0)  # connected and subscribed before the flight
        path = ROOT / "logs" / f"bench-{'rt' if realtime else 'ls'}.mcap"
        rec = Recorder(path, {"bench": "closed_loop"}, mirror=mirror)
    sim = SitlProcess(argv)
    cpu0 = time.process_time()
    try:
        port = sim.wait_ready()
        opts = BridgeOptions(
            output="motors",
            connect=f"tcp:127.0.0.1:{port}",
            rate=rate,
            lockstep=not realtime,
            heartbeat_timeout=10,
            busy_poll=busy_poll,
        )
        mission = Mission(make_scenario("step", duration=duration))
        bridge = Bridge(
            opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, recorder=rec, say=lambda s: None
        )
        viewers = [p.pid for p in (mirror, client) if p is not None]
        cpu_view0, wall0 = sum(_cpu_seconds(p) for p in viewers), time.monotonic()
        stats = bridge.run()
        sitl_cpu = _cpu_seconds(sim.proc.pid)
        if viewers:  # the live server's and the client's CPU during the flight, in cores
            view_cpu = (sum(_cpu_seconds(p) for p in viewers) - cpu_view0) / (time.monotonic() - wall0)
    finally:
        sim.stop()
        if rec is not None:
            rec.close()  # stops the live server too: the client then ends
    summary = stats.summary()
    if client is not None:
        out, _ = client.communicate(timeout=30)
        received = json.loads(out.strip().splitlines()[-1]) if out.strip() else {}
        summary["live_client_messages"] = sum(received.get("messages", {}).values())
        summary["live_client_channels"] = received.get("channels", 0)
        summary["live_server_and_client_cores"] = round(view_cpu, 3)
    cycles = max(1, stats.cycles)
    summary["bridge_cpu_us_per_cycle"] = round((time.process_time() - cpu0) / cycles * 1e6, 1)
    summary["sitl_cpu_us_per_cycle"] = round(sitl_cpu / cycles * 1e6, 1)
    return summary, stats, argv


def ab_pairs(
    pairs: int, rate: float, duration: float, record: bool, busy_poll: bool, client_nice: int = 0
) -> dict[str, Any]:
    """``pairs`` real-time flights with the live view off, then on, alternating; p99 [us], late fraction and the
    ratio on / off per pair, the median ratio, and the 1-minute load average before and after."""
    load0 = os.getloadavg()
    rows = []
    for _ in range(pairs):
        row: dict[str, Any] = {}
        for arm, live in (("off", False), ("on", True)):
            summary, stats, _argv = fly(rate, duration, True, record, busy_poll, live, client_nice)
            samples = stats.control_cycles + stats.skipped
            row[f"p99_us_{arm}"] = summary["latency_us_p99"]
            row[f"late_{arm}"] = round((stats.late + stats.skipped) / max(1, samples), 5)
            if live:
                row["live_server_and_client_cores"] = summary.get("live_server_and_client_cores")
            row["load_1min"] = round(os.getloadavg()[0], 2)
        row["ratio"] = round(row["p99_us_on"] / row["p99_us_off"], 3)
        rows.append(row)
    ratios = sorted(r["ratio"] for r in rows)
    mid = len(ratios) // 2
    median = ratios[mid] if len(ratios) % 2 else 0.5 * (ratios[mid - 1] + ratios[mid])
    return {
        "pairs": rows,
        "median_ratio_p99_on_off": round(median, 3),
        "pairs_within_10_percent": sum(r <= 1.10 for r in ratios),
        "baseline": "recording, no live view" if record else "no recording, no live view",
        "client_nice": client_nice,
        "rate_hz": rate,
        "duration_s": duration,
        "load_before": [round(x, 2) for x in load0],
        "load_after": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
    }


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (Linux /proc), NaN elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.closed_loop", description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    ap.add_argument("--lockstep-duration", type=float, default=5.0, help="step scenario length, lockstep run [s]")
    ap.add_argument("--realtime-duration", type=float, default=3.0, help="step scenario length, real-time run [s]")
    ap.add_argument("--record", action="store_true", help="record MCAP logs while measuring")
    ap.add_argument("--live", action="store_true", help="record and serve the live view, a client subscribed")
    ap.add_argument("--busy-poll", action="store_true", help="bridge spins on non-blocking reads (real-time run)")
    ap.add_argument("--ab", type=int, metavar="N", help="N real-time pairs live off / on, alternating (ABAB)")
    ap.add_argument(
        "--client-nice",
        type=int,
        default=0,
        metavar="N",
        help="run the viewer (the protocol client) at nice N (a viewer elsewhere, or one that yields)",
    )
    args = ap.parse_args(argv)
    if args.ab:
        print(json.dumps(ab_pairs(args.ab, args.rate, args.realtime_duration, args.record, args.busy_poll,
                                  args.client_nice)))  # fmt: skip
        return 0
    ls, _, ls_argv = fly(args.rate, args.lockstep_duration, realtime=False, record=args.record, live=args.live)
    rt, rt_stats, rt_argv = fly(
        args.rate, args.realtime_duration, realtime=True, record=args.record, busy_poll=args.busy_poll, live=args.live
    )
    late = rt_stats.late
    samples = rt_stats.control_cycles + rt_stats.skipped
    out = {
        "lockstep_realtime_factor": ls["realtime_factor"],
        "latency_us_p50": rt["latency_us_p50"],
        "latency_us_p99": rt["latency_us_p99"],
        "deadline_miss_fraction": round((late + rt_stats.skipped) / max(1, samples), 5),
        "latency_to_send_call_us_p50": rt["to_send_us_p50"],
        "latency_to_send_call_us_p99": rt["to_send_us_p99"],
        "rate_hz": args.rate,
        "recording": args.record or args.live,
        "live": {
            "on": args.live,
            "client_messages_lockstep": ls.get("live_client_messages"),
            "client_messages_realtime": rt.get("live_client_messages"),
            "client_channels": rt.get("live_client_channels"),
            "server_and_client_cores_realtime": rt.get("live_server_and_client_cores"),
        },
        "busy_poll": args.busy_poll,
        "lockstep": {
            k: ls[k]
            for k in (
                "control_cycles",
                "flight_time_s",
                "wall_time_s",
                "flight_wall_time_s",
                "compute_us_p50",
                "compute_us_p99",
                "latency_us_p50",
                "latency_us_p99",
                "final_pos_err_m",
                "bridge_cpu_us_per_cycle",
                "sitl_cpu_us_per_cycle",
            )
        },
        "realtime": {
            k: rt[k]
            for k in (
                "control_cycles",
                "flight_time_s",
                "wall_time_s",
                "flight_wall_time_s",
                "compute_us_p50",
                "compute_us_p99",
                "skipped_telemetry",
                "final_pos_err_m",
            )
        },
        "sitl_lockstep": " ".join(ls_argv),
        "sitl_realtime": " ".join(rt_argv),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
