"""The bridge's CPU per control cycle and its in->out latency, per link, rate and recording, optionally A/B.

    python -m bench.cpu [--links mavlink,zenoh,xrce] [--rates 250,1000] [--record both|on|off] [--seconds 8]
                        [--baseline REV] [--repeat 1] [--output rates]

Each case (link x rate x recording) is one real-time hover of ``--seconds`` against the SITL's PX4 role for that
link (``bench.link_loop.fly``: the one harness of the real-time benchmarks), flown in a child process of its own
so that every case starts from the same state. Each run prints one JSON line as soon as it ends: the case, the
code (``rev``), the load average (``os.getloadavg``) before and after, and the figures: ``cpu_us_per_cycle``
(the bridge process's CPU time over the flight / its control cycles there [us]: all the bridge's threads, not the
SITL), ``latency_us_p50`` / ``p99`` (wake-up with the newest telemetry to the set point sent [us]),
``late_fraction``, ``msgs_in_per_s``, ``skipped_deadlines``, ``bridge_cpu_percent`` and the rest of ``fly``'s.

``--baseline REV`` runs every case with the code of git revision REV as well, alternated with this tree's in one
run (old, new; then new, old for the next case, so a drift of the machine's load falls on both alike). REV is
checked out once as a detached git worktree in the temporary directory (``tiltlink-bench-<rev>``) and reused by
later runs (``git worktree remove`` it when done). The child of each side puts that side's tree first on its
path: its ``tiltlink`` and, through ``SitlProcess``, its ``sitl`` (the SITL streams what that code asks for).
The harness (this package) is this tree's for both sides, so it may use only what REV's bridge has too.

The last line is the summary: per case the median of the ``--repeat`` runs of each side, ``new_vs_old`` (new /
old per figure) and ``targets`` (issue 23, recording on: CPU per cycle <= 50 us at 1 kHz and <= 80 us at 250 Hz;
p50 <= 80 us, p99 <= 400 us, late < 0.5 % over MAVLink and Zenoh). Figures measured at a load average above 1
on this 2-core machine are not results (``load_max`` says it). With ``--floor`` (the default) the summary line
also holds ``floor``: `bench.floor` at the run's rates, measured once after the flights (``--no-floor`` leaves it
out): the least CPU per cycle that a CPython loop with one wake-up, one read and one send costs on this machine,
and the same loop in C, for the targets to be read against.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ("cpu_us_per_cycle", "latency_us_p50", "latency_us_p99", "late_fraction", "msgs_in_per_s",
           "bridge_cpu_percent", "skipped_deadlines")  # fmt: skip
#: [us] CPU per control cycle with recording, by control rate [Hz] (issue 23)
CPU_TARGET_US = {250.0: 80.0, 1000.0: 50.0}
LATENCY_TARGETS = {"latency_us_p50": 80.0, "latency_us_p99": 400.0, "late_fraction": 0.005}


def git(*args: str, cwd: Path = ROOT) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout.strip()


def baseline_tree(rev: str) -> Path:
    """A detached git worktree of ``rev`` (made once, reused while its HEAD is that commit)."""
    commit = git("rev-parse", "--verify", f"{rev}^{{commit}}")
    tree = Path(tempfile.gettempdir()) / f"tiltlink-bench-{commit[:12]}"
    if tree.is_dir():
        try:
            if git("rev-parse", "HEAD", cwd=tree) == commit:
                return tree
        except subprocess.CalledProcessError:
            pass
        raise SystemExit(f"{tree} exists but is not a worktree of {commit[:12]}: remove it and run again")
    git("worktree", "add", "--detach", str(tree), commit)
    return tree


def run_child(code: Path, link: str, rate: float, record: bool, seconds: float, output: str) -> dict[str, Any]:
    """One case flown by a child process with ``code``'s tiltlink; its JSON line, or ``error``."""
    argv = [sys.executable, "-m", "bench.cpu", "--one", f"{link},{rate:g},{int(record)}", "--code", str(code),
            "--seconds", f"{seconds:g}", "--output", output]  # fmt: skip
    load_before = round(os.getloadavg()[0], 2)
    try:
        done = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=seconds + 90.0)
        lines = done.stdout.strip().splitlines()
        row = json.loads(lines[-1]) if lines else {"error": done.stderr.strip()[-2000:] or f"exit {done.returncode}"}
    except subprocess.TimeoutExpired:  # (subprocess.run killed the child; its SITL is stopped by its finally)
        row = {"error": f"no result within {seconds + 90.0:g} s"}
    row.update(load_before=load_before, load_after=round(os.getloadavg()[0], 2))
    return row


def fly_here(code: Path, link: str, rate: float, record: bool, seconds: float, output: str) -> dict[str, Any]:
    """The child's side: ``code``'s tiltlink first on the path, then this tree's harness flies one case."""
    sys.path.insert(0, str(code))  # (bench is imported already, from this tree; tiltlink is not yet)
    import tiltlink
    from bench.link_loop import fly

    run = fly(link, rate, seconds, output, record=record)
    rev = git("rev-parse", "--short", "HEAD", cwd=code)
    dirty = bool(git("status", "--porcelain", "--untracked-files=no", cwd=code))
    tree = Path(tiltlink.__file__).resolve().parent.parent
    return {"link": link, "rate": rate, "record": record, "rev": rev + ("+" if dirty else ""), "code": str(tree),
            **run}  # fmt: skip


def summarize(rows: list[dict[str, Any]], baseline: bool) -> dict[str, Any]:
    """Per case: the median of each side's runs, new / old, and the issue's targets for the new side."""
    cases: dict[str, Any] = {}
    for row in rows:
        if "error" in row:
            continue
        key = f"{row['link']}_{row['rate']:g}_{'rec' if row['record'] else 'norec'}"
        case = cases.setdefault(key, {"new": [], "old": []})
        case[row["side"]].append(row)
    out: dict[str, Any] = {}
    for key, case in cases.items():
        entry: dict[str, Any] = {}
        for side in ("new", "old"):
            runs = case[side]
            if runs:
                entry[side] = {f: statistics.median(r.get(f) or 0.0 for r in runs) for f in FIGURES}
                entry[f"{side}_load_max"] = max(max(r["load_before"], r["load_after"]) for r in runs)
        if baseline and "new" in entry and "old" in entry:
            new, old = entry["new"], entry["old"]
            entry["new_vs_old"] = {f: round(new[f] / old[f], 3) if old[f] else None for f in FIGURES}
        first = (case["new"] or case["old"])[0]
        if "new" in entry and first["record"]:
            entry["targets"] = targets(first["link"], float(first["rate"]), entry["new"])
        out[key] = entry
    return out


def targets(link: str, rate: float, figures: dict[str, float]) -> dict[str, bool]:
    """Which of issue 23's targets ``figures`` (a recorded flight's) meet."""
    met: dict[str, bool] = {}
    if rate in CPU_TARGET_US:
        met["cpu_us_per_cycle"] = figures["cpu_us_per_cycle"] <= CPU_TARGET_US[rate]
    if link in ("mavlink", "zenoh"):
        for figure, limit in LATENCY_TARGETS.items():
            met[figure] = figures[figure] < limit if figure == "late_fraction" else figures[figure] <= limit
    return met


def measure_floor(rates: list[float]) -> dict[str, Any]:
    """`bench.floor` at ``rates``, 3 s runs, median of 3 (this tree's harness in this process)."""
    from bench.floor import measure

    return measure(rates, 3.0, 3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.cpu", description=__doc__.split("\n")[0])
    ap.add_argument("--links", default="mavlink,zenoh,xrce", help="links, comma-separated")
    ap.add_argument("--rates", default="250,1000", help="control rates [Hz], comma-separated")
    ap.add_argument("--record", default="both", choices=("both", "on", "off"), help="recording on, off or both")
    ap.add_argument("--seconds", type=float, default=8.0, help="hover length per run [s]")
    ap.add_argument("--output", default="rates", choices=("rates", "torque-thrust", "motors"))
    ap.add_argument("--baseline", metavar="REV", help="also run each case with the code of git revision REV")
    ap.add_argument("--repeat", type=int, default=1, help="runs per case and side (the summary takes the median)")
    ap.add_argument("--floor", action=argparse.BooleanOptionalAction, default=True,
                    help="also measure bench.floor at these rates (the summary's floor)")  # fmt: skip
    ap.add_argument("--one", help=argparse.SUPPRESS)  # the child: LINK,RATE,RECORD
    ap.add_argument("--code", help=argparse.SUPPRESS)  # the child: the tree whose tiltlink flies
    args = ap.parse_args(argv)
    if args.one:
        link, rate, record = args.one.split(",")
        row = fly_here(Path(args.code), link, float(rate), record == "1", args.seconds, args.output)
        print(json.dumps(row), flush=True)
        return 0
    sides = {"new": ROOT}
    if args.baseline:
        sides["old"] = baseline_tree(args.baseline)
    records = {"both": (False, True), "on": (True,), "off": (False,)}[args.record]
    cases = list(itertools.product(args.links.split(","), (float(r) for r in args.rates.split(",")), records))
    rows: list[dict[str, Any]] = []
    n = 0
    for _ in range(args.repeat):
        for link, rate, record in cases:
            order = list(sides.items())
            if n % 2:
                order.reverse()
            n += 1
            for side, code in order:
                row = {"side": side, **run_child(code, link, rate, record, args.seconds, args.output)}
                row.setdefault("link", link)
                row.setdefault("rate", rate)
                row.setdefault("record", record)
                rows.append(row)
                print(json.dumps(row), flush=True)
    summary = summarize(rows, bool(args.baseline))
    floor = measure_floor(sorted({rate for _, rate, _ in cases})) if args.floor else None
    print(json.dumps({"summary": summary, "floor": floor, "seconds": args.seconds, "output": args.output,
                      "baseline": args.baseline, "repeat": args.repeat}), flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
