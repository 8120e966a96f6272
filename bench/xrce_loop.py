"""The bridge as PX4's uXRCE-DDS agent against the SITL's client in real time, with MAVLink and Zenoh in the same run.

    python -m bench.xrce_loop [--rates 250,1000] [--duration 3] [--output rates]

For each control rate, one real-time hover over each link (``bench.link_loop.fly``, whose docstring lists the
figures: in->out latency p50/p99, late fraction, messages and, over XRCE, datagrams per second both ways, CPU per
process, connect time with XRCE's session and first-sample milestones). Prints one JSON object with the runs and
``xrce_vs_mavlink`` / ``xrce_vs_zenoh``: the XRCE figure divided by the other link's, per rate. MAVLink (the
SITL's px4-1.14 profile) streams rates set points only, so with ``--output`` other than ``rates`` it is left out.

XRCE's connect time is dominated by PX4's time sync (500 TIMESTAMPs at 83/s, about 6 s) before its entities
exist; MAVLink's and Zenoh's by the SITL's start-up.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from bench.link_loop import CONFIG, fly, ratios


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.xrce_loop", description=__doc__.split("\n")[0])
    ap.add_argument("--rates", default="250,1000", help="control rates [Hz], comma-separated")
    ap.add_argument("--duration", type=float, default=3.0, help="hover scenario length [s]")
    ap.add_argument("--output", default="rates", choices=("rates", "torque-thrust", "motors"))
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",")]
    links = ("xrce", "zenoh", "mavlink") if args.output == "rates" else ("xrce", "zenoh")
    out: dict[str, Any] = {"output": args.output, "config": CONFIG.name, "runs": {}}
    for other in links[1:]:
        out[f"xrce_vs_{other}"] = {}
    for rate in rates:
        runs = {link: fly(link, rate, args.duration, args.output) for link in links}
        for link, run in runs.items():
            out["runs"][f"{link}_{rate:g}"] = run
        for other in links[1:]:
            out[f"xrce_vs_{other}"][f"{rate:g}"] = ratios(runs["xrce"], runs[other], (*_COMPARED, "connect_s"))
    print(json.dumps(out))
    return 0


_COMPARED = ("latency_us_p50", "latency_us_p99", "late_fraction", "msgs_in_per_s", "bridge_cpu_percent",
             "sitl_cpu_percent")  # fmt: skip


if __name__ == "__main__":
    raise SystemExit(main())
