"""``python -m bench.soak --minutes 30``: a long real-time hover, sampling the memory of both processes.

``tiltlink run --output rates --realtime`` against ``python -m sitl autopilot`` on loopback (free ports, both
stopped by PID), hovering for ``--minutes``. Every ``--every`` seconds the resident set size (VmRSS) of both
processes is read from /proc. Prints one JSON object: the samples, each process's RSS slope after a one-minute
warm-up (least squares, MB per hour), RSS at the start, after the warm-up and at the end, the machine's load
average beside each sample (the machine is shared), the bridge's summary (late cycles = deadline misses, final
error), and, with ``--record DIR``, the log's bytes per second and the peak RSS (ru_maxrss) and wall time of
``tiltlink review LOG --json`` on it. ``--out FILE`` also writes the JSON there. ``--tracemalloc DIR``: the
bridge runs under tracemalloc (``bench.traced``), a heap snapshot a minute, and the JSON says what grew.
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

from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "hummingbird.toml"


def rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def slope_mb_per_hour(ts: list[float], ys: list[float]) -> float | None:
    """Least-squares slope [MB/h] of ``ys`` [MB] over ``ts`` [s]."""
    n = len(ts)
    if n < 3:
        return None
    mt, my = sum(ts) / n, sum(ys) / n
    den = sum((t - mt) ** 2 for t in ts)
    return None if den == 0 else sum((t - mt) * (y - my) for t, y in zip(ts, ys, strict=True)) / den * 3600.0


def review_peak(log: Path, env: dict[str, str]) -> dict[str, Any]:
    """Run ``tiltlink review LOG --json``: its exit code, peak RSS [MB] (ru_maxrss of the child) and wall time [s]."""
    t0 = time.monotonic()
    argv = [sys.executable, "-m", "tiltlink.app.cli", "review", str(log), "--json"]
    proc = subprocess.Popen(argv, cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    _, status, usage = os.wait4(proc.pid, 0)  # (reaps it: ru_maxrss is the child's own peak)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return {
        "exit": proc.returncode,
        "peak_rss_mb": round(usage.ru_maxrss / 1024.0, 1),
        "wall_s": round(time.monotonic() - t0, 1),
        "log_mb": round(log.stat().st_size / 2**20, 1),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.soak", description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--every", type=float, default=10.0, help="sampling period [s]")
    ap.add_argument("--warmup", type=float, default=60.0, help="samples before this [s] are left out of the slope")
    ap.add_argument("--record", metavar="DIR", help="record the flight's log into DIR (default: no log)")
    ap.add_argument("--out", metavar="FILE", help="also write the JSON object to FILE")
    ap.add_argument("--tracemalloc", metavar="DIR", help="run the bridge under tracemalloc, a snapshot a minute "
                    "into DIR; the JSON then says what grew between them (bench.traced)")  # fmt: skip
    ap.add_argument(
        "--bridge-args",
        default="",
        metavar="ARGS",
        help="more options for tiltlink run, e.g. '--max-age 0.25 --grace 2 --reconnect' on a loaded machine",
    )
    args = ap.parse_args(argv)
    port = free_udp_port()
    sitl = SitlProcess(["autopilot", "--config", str(CONFIG), "--port", "0", "--peer", f"127.0.0.1:{port}",
                        "--rate", "250"])  # fmt: skip
    bridge: subprocess.Popen[str] | None = None
    samples: list[dict[str, Any]] = []
    log_path = None
    try:
        sitl.wait_ready()
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        rec = ["--no-record"]
        errors: Any = subprocess.DEVNULL
        if args.record:
            log_path = Path(args.record) / "soak.mcap"
            rec = ["--record", str(log_path)]
            log_path.parent.mkdir(parents=True, exist_ok=True)
            errors = (log_path.parent / "soak-bridge.err").open("w")  # the bridge's stderr, for diagnosis
        traced = ["bench.traced", args.tracemalloc, "60"] if args.tracemalloc else []
        argv2 = [sys.executable, "-m", *traced, "tiltlink.app.cli", "run", "--output", "rates", "--realtime", "--quiet",
                 "--json",
                 "--config", str(CONFIG), "--connect", f"udpin:127.0.0.1:{port}", "--scenario", "hover",
                 "--scenario-option", f"duration={args.minutes * 60.0}", "--takeoff", "1", *rec,
                 *args.bridge_args.split()]  # fmt: skip
        bridge = subprocess.Popen(argv2, cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                  stderr=errors, text=True)  # fmt: skip
        t0 = time.monotonic()
        while bridge.poll() is None:
            t = time.monotonic() - t0
            b, s = rss_mb(bridge.pid), rss_mb(sitl.proc.pid)
            if b is not None and s is not None and b > 20.0:  # (~1 MB while the bridge's interpreter starts)
                load = os.getloadavg()[0]
                samples.append({"t_s": round(t, 1), "bridge_mb": round(b, 2), "sitl_mb": round(s, 2), "load1": load})
            deadline = t0 + len(samples) * args.every
            while bridge.poll() is None and time.monotonic() < deadline:
                time.sleep(0.2)
        out_text = bridge.stdout.read() if bridge.stdout else ""
    finally:
        if bridge is not None and bridge.poll() is None:
            bridge.kill()
            bridge.wait(3.0)
        sitl.stop()
    summary: dict[str, Any] = {}
    for line in reversed(out_text.splitlines()):
        if line.startswith("{"):
            summary = json.loads(line)
            break
    warm = [x for x in samples if x["t_s"] >= args.warmup]
    ts = [x["t_s"] for x in warm]
    out: dict[str, Any] = {
        "minutes": args.minutes,
        "bridge_args": args.bridge_args,
        "bridge_exit": bridge.returncode if bridge is not None else None,
        "rss_slope_mb_per_h": {
            "bridge": slope_mb_per_hour(ts, [x["bridge_mb"] for x in warm]),
            "sitl": slope_mb_per_hour(ts, [x["sitl_mb"] for x in warm]),
        },
        "rss_after_warmup_mb": {
            k: [min(x[f"{k}_mb"] for x in warm), max(x[f"{k}_mb"] for x in warm)] if warm else None
            for k in ("bridge", "sitl")
        },
        "rss_mb": {
            k: {
                "start": samples[0][f"{k}_mb"] if samples else None,
                "after_warmup": warm[0][f"{k}_mb"] if warm else None,
                "end": samples[-1][f"{k}_mb"] if samples else None,
            }
            for k in ("bridge", "sitl")
        },
        "load1": {
            "min": min(x["load1"] for x in samples) if samples else None,
            "mean": round(sum(x["load1"] for x in samples) / len(samples), 2) if samples else None,
            "max": max(x["load1"] for x in samples) if samples else None,
        },
        "late_fraction": summary.get("late_fraction"),
        "late_cycles": round(summary["late_fraction"] * summary["control_cycles"])
        if summary.get("late_fraction") is not None and summary.get("control_cycles")
        else None,
        "held_cycles": summary.get("held_cycles"),
        "control_cycles": summary.get("control_cycles"),
        "final_pos_err_m": summary.get("final_pos_err_m"),
        "samples": samples,
    }
    if log_path is not None and log_path.exists() and summary.get("wall_time_s"):
        out["log_bytes_per_s"] = round(log_path.stat().st_size / summary["wall_time_s"])
        out["review"] = review_peak(log_path, env)
    if args.tracemalloc:
        from bench.traced import compare

        out["tracemalloc"] = compare(args.tracemalloc)
    text = json.dumps(out)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0 if out["bridge_exit"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
