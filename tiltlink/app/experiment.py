"""``tiltlink experiment NAME``: the command line of ``tiltlink.experiments`` (see its docstring)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tiltlink.experiments import EXPERIMENTS, run_experiment
from tiltlink.experiments.common import Result, load

DESCRIPTION = "the paper's experiments (Fig. 4-12) and a convergence sweep, with claims as numbers"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="tiltlink experiment", description=DESCRIPTION)
    p.add_argument("name", choices=EXPERIMENTS)
    p.add_argument(
        "--through",
        choices=("process", "mavlink", "zenoh"),
        default="process",
        help="process (default): core + SITL dynamics in one process; mavlink / zenoh: through the bridge against "
        "the SITL over that link (recovery and flip)",
    )
    p.add_argument("--plot", metavar="PNG", help="draw the paper-style figure (needs matplotlib)")
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--markdown", metavar="MD", help="also write the claims and metrics as a Markdown table")
    p.add_argument("--quick", action="store_true", help="the reduced form used by the tests")
    p.add_argument("--config", metavar="TOML", help="vehicle file (default configs/hummingbird.toml)")
    p.add_argument("--record", metavar="DIR", default="logs/experiments", help="MCAP output directory")
    p.add_argument("--no-record", action="store_true", help="do not write MCAP files")
    p.add_argument("--realistic", action="store_true", help="flip: plant with 15 ms rotor lag and +10 %% inertia")
    p.add_argument("-n", type=int, help="sweep: number of initial conditions (default 10000; 200 with --quick)")
    p.add_argument("--seed", type=int, default=0, help="sweep: random seed")
    return p  # fmt: skip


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
    options: dict[str, Any] = {"config": args.config, "through": args.through}
    if args.name == "flip":
        options["realistic"] = args.realistic
    if args.name == "sweep":
        options.update(n=args.n, seed=args.seed)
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
    if args.plot:
        try:
            from tiltlink.experiments.plots import plot
        except ImportError as exc:
            print(f"tiltlink experiment: --plot needs matplotlib ({exc}); pip install matplotlib", file=sys.stderr)
            return 2
        plot(result, args.plot)
        result.notes.append(f"figure written to {args.plot}")
    if args.markdown:
        cmd = "tiltlink experiment " + " ".join(a for a in (argv if argv is not None else sys.argv[1:]))
        Path(args.markdown).write_text(format_markdown(result, cmd), encoding="utf-8")
    if args.json:
        print(json.dumps(result.as_json(), indent=2))
    else:
        print(format_table(result))
        print(format_cases(result))
    return 0 if result.passed else 1
