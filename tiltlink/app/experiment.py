"""``tiltlink experiment NAME``: the command line of ``tiltlink.experiments`` (see its docstring)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tiltlink.experiments import EXPERIMENTS, run_experiment
from tiltlink.experiments.common import Result, load
from tiltlink.extras import installed_extras, missing_extra

DESCRIPTION = "the paper's experiments (Fig. 4-12) and a convergence sweep, with claims as numbers"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tiltlink experiment", description=DESCRIPTION)
    p.add_argument("name", choices=EXPERIMENTS)
    p.add_argument(
        "--through",
        choices=("process", "mavlink", "zenoh", "xrce"),
        default="process",
        help="process (default): core + SITL dynamics in one process; mavlink / zenoh / xrce: through the bridge "
        "against "
        "the SITL over that link (recovery and flip)",
    )
    p.add_argument("--plot", metavar="PNG", help="draw the paper-style figure (needs matplotlib)")
    p.add_argument("--json", action="store_true", help="print the results as JSON (no progress bar)")
    p.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="no progress bar (it is drawn on stderr, and only when stderr is a terminal)",
    )
    p.add_argument("--markdown", metavar="MD", help="also write the claims and metrics as a Markdown table")
    p.add_argument("--quick", action="store_true", help="the reduced form used by the tests")
    p.add_argument("--config", metavar="FILE|NAME", help="vehicle file or bundled config name (default hummingbird)")
    p.add_argument("--record", metavar="DIR", default="logs/experiments", help="MCAP output directory")
    p.add_argument("--no-record", action="store_true", help="do not write MCAP files")
    p.add_argument("--realistic", action="store_true", help="flip: plant with 15 ms rotor lag and +10 %% inertia")
    p.add_argument(
        "--position-integral",
        choices=("on", "off"),
        default="off",
        help="recovery, flip: integral action in the position loop, beyond the paper (default off: the paper's PD "
        "loop (48), so the numbers are the paper's experiment)",
    )
    p.add_argument("-n", type=int, help="sweep: number of initial conditions (default 10000; 200 with --quick)")
    p.add_argument("--seed", type=int, default=0, help="sweep: random seed")
    p.add_argument("--horizon", type=float, metavar="S", help="sweep: simulated time per run (default 10 s)")
    p.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="sweep: run on the Dask cluster whose scheduler is at ADDR "
        "(tcp://HOST:8786); its workers need tiltlink installed",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="sweep --scheduler: give up reaching the scheduler after S seconds (default 10)",
    )
    p.add_argument("--workers", type=int, metavar="N", help="sweep: start a local Dask cluster of N processes")
    p.add_argument(
        "--chunk",
        type=int,
        default=1000,
        metavar="N",
        help="sweep: runs per task (default 1000; the result does not depend on it)",
    )
    p.add_argument(
        "--vary",
        action="append",
        metavar="KEY=LO:HI:N",
        help="sweep: a robustness map over plant parameters (repeatable; keys: inertia, inertia_xy, "
        "inertia_z, rotor_lag [s], arm_length, kappa; factors except rotor_lag)",
    )
    p.add_argument(
        "--cases",
        metavar="LIST",
        help="sweep --vary: comma-separated cases (default: proposed, conventional, proposed_sat, conventional_sat)",
    )
    return p


def format_table(result: Result) -> str:
    """The claims as a text table: PASS/FAIL, value, claim."""
    lines = [f"{result.name}: {sum(c['pass'] for c in result.claims)}/{len(result.claims)} claims pass"]
    for c in result.claims:
        lines.append(f"  {'PASS' if c['pass'] else 'FAIL'}  {c['value']:>12.5g}  {c['claim']}")
    lines.extend(f"  note: {n}" for n in result.notes)
    return "\n".join(lines)


def format_markdown(result: Result, command: str) -> str:
    """The claims and metrics as Markdown (for docs/results), with the command that produced them."""
    lines = [f"### {result.name}", "", f"`{command}`", "", "| | value | claim |", "|---|---:|---|"]
    for c in result.claims:
        text = c["claim"].replace("|", "\\|")
        lines.append(f"| {'PASS' if c['pass'] else '**FAIL**'} | {c['value']:.4g} | {text} |")
    keys: list[str] = []
    for metrics in result.cases.values():
        keys += [k for k in metrics if k not in keys]
    lines += ["", "| case | " + " | ".join(keys) + " |", "|---|" + "---:|" * len(keys)]
    for case, metrics in result.cases.items():
        lines.append(f"| {case} | " + " | ".join(f"{metrics[k]:.4g}" if k in metrics else "" for k in keys) + " |")
    lines += [""] + [f"- {n}" for n in result.notes] + [""]
    return "\n".join(lines)


def format_cases(result: Result) -> str:
    out = []
    for case, metrics in result.cases.items():
        out.append(f"  [{case}] " + ", ".join(f"{k}={v:.4g}" for k, v in metrics.items()))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.plot and "plot" not in installed_extras():  # before the experiment, not after it
        print(f"tiltlink experiment: {missing_extra('plot', '--plot')}", file=sys.stderr)
        return 2
    # progress: None = a bar on stderr when it is a terminal (tiltlink.progress); never with -q or --json
    progress = False if args.quiet or args.json else None
    options: dict[str, Any] = {"config": args.config, "through": args.through, "progress": progress}
    if args.name in ("recovery", "flip"):
        options["position_integral"] = args.position_integral == "on"
    if args.name == "flip":
        options["realistic"] = args.realistic
    if args.name == "sweep":
        if args.scheduler and args.workers is not None:
            print("tiltlink experiment: give --scheduler or --workers, not both", file=sys.stderr)
            return 2
        cases = [c.strip() for c in args.cases.split(",") if c.strip()] if args.cases else None
        options.update(n=args.n, seed=args.seed, horizon=args.horizon, scheduler=args.scheduler,
                       workers=args.workers, chunk=args.chunk, vary=args.vary, cases=cases,
                       timeout=args.connect_timeout)  # fmt: skip
    try:
        result = run_experiment(args.name, quick=args.quick, **options)
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"tiltlink experiment: {exc}", file=sys.stderr)
        return 2
    if result.traces and not args.no_record:
        from tiltlink.experiments.runner import record

        cfg, _ = load(args.config)
        paths = record(result.traces, Path(args.record), args.name, cfg)
        result.notes.append(f"recorded {len(paths)} MCAP file(s) in {args.record}")
    is_map = result.name == "sweep-map"
    if args.plot:
        try:
            if is_map:
                from tiltlink.experiments.robustness import plot_map as plot
            else:
                from tiltlink.experiments.plots import plot
            plot(result, args.plot)
        except ImportError as exc:
            print(f"tiltlink experiment: {exc}", file=sys.stderr)
            return 2
        except ValueError as exc:
            print(f"tiltlink experiment: {exc}", file=sys.stderr)
            return 2
        result.notes.append(f"figure written to {args.plot}")
    if args.markdown:
        cmd = "tiltlink experiment " + " ".join(a for a in (argv if argv is not None else sys.argv[1:]))
        if is_map:
            from tiltlink.experiments.robustness import markdown
        else:
            markdown = format_markdown
        Path(args.markdown).write_text(markdown(result, cmd), encoding="utf-8")
    if args.json:
        if is_map:
            from tiltlink.experiments.robustness import map_json

            print(json.dumps(map_json(result), indent=2))
        else:
            print(json.dumps(result.as_json(), indent=2))
    elif is_map:
        from tiltlink.experiments.robustness import tables

        print(format_table(result))
        print(tables(result))
    else:
        print(format_table(result))
        print(format_cases(result))
    return 0 if result.passed else 1
