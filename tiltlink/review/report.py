"""`tiltlink review LOG [--plot PNG] [--compare LOG2] [--csv DIR] [--json]`: the summary of
``tiltlink.review.summary`` as a table (or JSON), side by side with a second log, plus CSV export and plots.

``--ulog PX4.ulg`` puts PX4's own log of the flight beside it (`tiltlink.review.px4log`).
``--repair OUT`` writes what was recovered from a damaged or unfinished log as a complete, indexed MCAP file.
``--plot`` draws the paper's Fig. 6-8 / 10-12 style figure (needs matplotlib: ``pip install tiltlink[plot]``).

Memory: the summary and the plot's series come from one streamed pass over each log (bounded: see
``tiltlink.review.summary`` and ``tiltlink.review.plot``). ``--csv``, ``--repair`` and ``--ulog`` still read
the log whole into memory (and pyulog reads the whole ULog).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from tiltlink.log.export import repair, write_csv
from tiltlink.log.read import LogError, LogFile, Record, open_log, read_log
from tiltlink.log.wire_schema import WIRE_PROTOCOLS, split_wire_topic
from tiltlink.progress import bar
from tiltlink.review.plot import PlotData, PlotUnavailable, plot, require_matplotlib
from tiltlink.review.px4log import UlogError, compare, read_ulog
from tiltlink.review.px4plot import plot_px4
from tiltlink.review.summary import Summary, file_order, review_records


def _fmt(x: Any, scale: float = 1.0, digits: int = 3, unit: str = "") -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "NO"
    if isinstance(x, int | float):
        v = x * scale
        return f"{v:.{digits}f}{unit}"
    return str(x)


def _rows(s: Summary) -> list[tuple[str, str]]:
    """(label, value) rows of the summary table."""
    loop, err, st, alloc, ob = s["loop"], s["errors"], s["settle"], s["allocation"], s["offboard"]
    rows: list[tuple[str, str]] = [
        (
            "run",
            " ".join(
                f"{v}"
                for v in (
                    s["run"].get("scenario"),
                    s["run"].get("law"),
                    s["run"].get("allocation"),
                    s["run"].get("output"),
                )
                if v
            ),
        ),
        ("duration [s]", _fmt(s["duration_s"], digits=2)),
        ("file complete", _fmt(s["complete"])),
        ("setpoints sent / max gap [ms]", f"{ob['setpoints']} / {_fmt(ob['max_gap_s'], 1e3, 1)}"),
        ("offboard 2 Hz rule kept", _fmt(ob["ok"]) if ob["setpoints"] else "-"),
        (
            "loop period mean / jitter [ms]",
            f"{_fmt(loop['period_mean_s'], 1e3)} / {_fmt(loop['period_jitter_s'], 1e3)}",
        ),
        ("loop period p99 / max [ms]", f"{_fmt(loop['period_p99_s'], 1e3)} / {_fmt(loop['period_max_s'], 1e3)}"),
        ("late cycles", f"{loop['late_cycles']} of {loop['cycles']} ({_fmt(loop['late_fraction'], 100, 2)} %)"),
        (
            "compute mean / p99 / max [ms]",
            " / ".join(_fmt(loop[k], 1e3) for k in ("compute_mean_s", "compute_p99_s", "compute_max_s")),
        ),
        (
            "telemetry age mean / max [ms]",
            f"{_fmt(loop['telemetry_age_mean_s'], 1e3)} / {_fmt(loop['telemetry_age_max_s'], 1e3)}",
        ),
        (
            f"error window ({err['window']}) [s]",
            f"{_fmt(err['window_s'][0], digits=2)} .. {_fmt(err['window_s'][1], digits=2)}",
        ),
        ("reduced-attitude error RMS / max [deg]", f"{_fmt(err['red_rms_deg'])} / {_fmt(err['red_max_deg'])}"),
        ("yaw error RMS / max [deg]", f"{_fmt(err['yaw_rms_deg'])} / {_fmt(err['yaw_max_deg'])}"),
        ("position error RMS / max [m]", f"{_fmt(err['pos_rms_m'])} / {_fmt(err['pos_max_m'])}"),
        (f"settle: position ({st['pos_band_m']} m) [s]", _fmt(st["pos_s"])),
        (f"settle: reduced att. ({st['att_band_deg']} deg) [s]", _fmt(st["red_s"])),
        (f"settle: yaw ({st['att_band_deg']} deg) [s]", _fmt(st["yaw_s"])),
        *_hold_rows(s.get("hold")),
        (
            "tilt / thrust / yaw limited [% cycles]",
            " / ".join(_fmt(alloc[f"{k}_limited_fraction"], 100, 1) for k in ("tilt", "thrust", "yaw")),
        ),
    ]
    for m in s["saturation"]["motors"]:
        rows.append((f"motor {m['motor']} at u_min / u_max [s]", f"{_fmt(m['at_min_s'])} / {_fmt(m['at_max_s'])}"))
    if s.get("px4"):
        rows += _px4_rows(s["px4"])
    return rows


def _hold_rows(h: dict[str, Any] | None) -> list[tuple[str, str]]:
    """The hold's rows: its steady-state error and what the estimator reports while the vehicle should be still."""
    h = h or {}
    w = h.get("window_s")
    over = f"{w[1] - w[0]:.1f} s" if w else "-"
    still = h.get("still_but_reports_speed")
    note = "-" if still is None else ("STILL BUT REPORTS SPEED (a velocity-estimate bias)" if still else "consistent")
    return [
        ("hold [s] / averaged over its last", f"{_fmt(h.get('hold_s'), digits=2)} / {over}"),
        ("hold: steady-state error [m]", _fmt(h.get("pos_error_mean_m"))),
        ("hold: steady-state error x / y / z [m]", _triple(h.get("pos_error_mean_xyz_m"))),
        ("hold: reported velocity / position rate [m/s]",
         f"{_fmt(h.get('velocity_mean_m_s'))} / {_fmt(h.get('position_rate_m_s'))}"),
        ("hold: estimator at rest", note),
    ]  # fmt: skip


def _triple(xs: Sequence[Any] | None, scale: float = 1.0, digits: int = 3) -> str:
    return " / ".join(_fmt(x, scale, digits) for x in xs) if xs else "-"


def _px4_rows(px: dict[str, Any]) -> list[tuple[str, str]]:
    """The PX4 ULog rows (``--ulog``): what tiltlink commanded against what PX4 did."""
    al = px["alignment"]
    w0, w1 = px["window_s"]
    rows = [
        ("PX4 log (ULog)", f"{Path(px['file']).name}, {al['method']} offset {_fmt(al['offset_s'], digits=3)} s"),
        ("PX4 compared over [s] (whole log)", f"{w0:.2f} .. {w1:.2f}"),
    ]
    rates, motors = px.get("rates", {}), px.get("motors", {})
    att, pos, sat, fs = px.get("attitude", {}), px.get("position", {}), px.get("saturation", {}), px["failsafe"]
    rows += [
        ("PX4 rate sp - commanded RMS x/y/z [rad/s]", _triple(rates.get("diff_rms_rad_s"))),
        ("PX4 motors mean", _triple(motors.get("mean"))),
        ("PX4 motors at max [% samples]", _triple(motors.get("at_max_fraction"), 100, 1)),
        ("PX4 motors - commanded RMS", _triple(motors.get("vs_commanded_rms"))),
        (
            "PX4-estimated red. error RMS/max [deg]",
            f"{_fmt(att.get('red_rms_deg'))} / {_fmt(att.get('red_max_deg'))}",
        ),
        (
            "PX4-estimated yaw error RMS/max [deg]",
            f"{_fmt(att.get('yaw_rms_deg'))} / {_fmt(att.get('yaw_max_deg'))}",
        ),
        ("PX4-estimated pos. error RMS/max [m]", f"{_fmt(pos.get('err_rms_m'))} / {_fmt(pos.get('err_max_m'))}"),
        (
            "PX4 failsafe",
            "-" if fs["failsafe"] is None else (f"YES at {fs['first_failsafe_s']:.2f} s" if fs["failsafe"] else "no"),
        ),
        ("PX4 failsafe flags set", ", ".join(fs["flags_set"]) or "none"),
        (
            "PX4 torque / thrust not achieved [%]",
            f"{_fmt(sat.get('torque_not_achieved_fraction'), 100, 1)} / "
            f"{_fmt(sat.get('thrust_not_achieved_fraction'), 100, 1)}",
        ),
    ]
    return rows


def _rate_cells(r: dict[str, Any]) -> str:
    rate, gap, at = _fmt(r["rate_hz"], digits=1), _fmt(r["max_gap_s"], 1e3, 1), _fmt(r["max_gap_at_s"], digits=2)
    return f" {r['count']:8d} {rate:>9s} {gap:>10s} @ {at}"


def format_summary(runs: Sequence[Summary]) -> str:
    """The summary table, one value column per run, then rates and events."""
    lines: list[str] = []
    for s in runs:
        if s["warning"]:
            lines.append(f"WARNING: {s['warning']}")
    tables = [_rows(s) for s in runs]
    labels = [label for label, _ in tables[0]]
    width = max(len(label) for label in labels) + 2
    header = "".ljust(width) + "".join(Path(s["file"]).name[:30].ljust(32) for s in runs)
    lines.append(header.rstrip())
    for i, label in enumerate(labels):
        values = [t[i][1] if i < len(t) and t[i][0] == label else "-" for t in tables]
        lines.append((label.ljust(width) + "".join(v.ljust(32) for v in values)).rstrip())
    for s in runs:
        lines.append("")
        lines.append(f"message rates ({Path(s['file']).name}): topic  count  rate [Hz]  largest gap [ms] at [s]")
        for topic, r in sorted(s["rates"].items()):
            if r["count"] and split_wire_topic(topic) is None:  # frames: by link message below
                lines.append(f"  {topic:38s}" + _rate_cells(r))
        for protocol in WIRE_PROTOCOLS:
            for direction, table in s.get(protocol, {}).items():
                for name, r in table.items():
                    lines.append(f"  {protocol:7s} {direction:3s} {name:26s}" + _rate_cells(r))
        if s["events"]:
            lines.append(f"events ({len(s['events'])}):")
            shown = s["events"] if len(s["events"]) <= 60 else [*s["events"][:30], None, *s["events"][-29:]]
            for e in shown:
                lines.append("  ..." if e is None else f"  {e['t']:9.3f} s  {e['level']:5s} {e['message']}")
    return "\n".join(lines)


# --- command line ------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tiltlink review", description="Summarize (and plot) a tiltlink flight log.")
    p.add_argument("log", help="MCAP log written by tiltlink run")
    p.add_argument("--plot", metavar="PNG", help="write a figure (needs matplotlib: pip install tiltlink[plot])")
    p.add_argument("--compare", metavar="LOG2", help="a second log shown side by side")
    p.add_argument("--csv", metavar="DIR", help="export every topic as CSV into DIR")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument(
        "--repair", metavar="OUT", help="write what was recovered as a complete MCAP file (after kill -9 / power loss)"
    )
    p.add_argument(
        "--ulog",
        metavar="ULG",
        help="PX4's own log of the flight: aligned on wall-clock time and compared (summary, --json, --plot)",
    )
    p.add_argument("--settle-pos", type=float, default=0.05, metavar="M", help="position settling band [m]")
    p.add_argument("--settle-deg", type=float, default=2.0, metavar="DEG", help="attitude settling band [deg]")
    return p


def _reading_bar(log: LogFile, records: Iterator[Record], enabled: bool | None) -> Iterator[Record]:
    """``records`` with a bar of the bytes read (stderr, on a terminal only: tiltlink.progress; off with --json):
    a long log streams for tens of seconds (a 418 MB log: 43 s)."""
    with bar(log.size, f"review {log.path.name}", enabled, unit="B", unit_scale=True) as shown:
        for k, rec in enumerate(records):
            if k % 20_000 == 0:
                shown.update(log.bytes_read - shown.n)
            yield rec
        shown.update(log.bytes_read - shown.n)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``tiltlink review``; returns the exit code (0 ok, 2 bad input: an unreadable or non-MCAP
    log, a missing optional package, a failed repair)."""
    args = build_parser().parse_args(argv)
    if args.plot:  # before any output: a missing matplotlib must not come after the whole review
        try:
            require_matplotlib()
        except PlotUnavailable as exc:
            print(f"tiltlink review: {exc}", file=sys.stderr)
            return 2
    whole = bool(args.csv or args.repair or args.ulog)  # these need every message in memory
    logs: list[LogFile] = []
    runs: list[Summary] = []
    plots: list[PlotData] = []
    for path in [args.log] + ([args.compare] if args.compare else []):
        try:
            if whole:
                log = read_log(path)
                records = file_order(log)
            else:
                log, records = open_log(path)
                records = _reading_bar(log, records, False if args.json else None)
        except LogError as exc:
            print(f"tiltlink review: {exc}", file=sys.stderr)
            return 2
        data = PlotData(log.path) if args.plot else None
        runs.append(review_records(log, records, args.settle_pos, args.settle_deg, data))
        if data is not None:
            data.meta = log.tiltlink_metadata
            plots.append(data)
        if log.warning and args.json:
            print(f"warning: {log.warning}", file=sys.stderr)
        logs.append(log)
    px4 = None
    if args.ulog:
        try:
            px4 = compare(logs[0], read_ulog(args.ulog), args.ulog)
        except UlogError as exc:
            print(f"tiltlink review: --ulog: {exc}", file=sys.stderr)
            return 2
        runs[0]["px4"] = px4.summary
    if args.json:
        print(json.dumps(runs[0] if len(runs) == 1 else {"runs": runs}, indent=1, allow_nan=False))
    else:
        print(format_summary(runs))
    if args.csv:
        for i, log in enumerate(logs):
            directory = Path(args.csv) if i == 0 else Path(args.csv) / "compare"
            paths = write_csv(log, directory)
            print(f"wrote {len(paths)} CSV files to {directory}", file=sys.stderr)
    if args.repair:
        try:
            out = repair(logs[0], args.repair, progress=False if args.json else None)  # --json: no bar
        except (OSError, ValueError) as exc:
            print(f"tiltlink review: --repair: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {out} ({logs[0].message_count} messages)", file=sys.stderr)
    if args.plot:
        try:
            png = plot(plots, args.plot)
        except PlotUnavailable as exc:
            print(f"tiltlink review: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {png}", file=sys.stderr)
        if px4 is not None:
            print(f"wrote {plot_px4(px4, logs[0], args.plot)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
