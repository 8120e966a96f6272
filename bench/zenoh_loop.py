"""The bridge against the SITL's PX4 roles in real time, over Zenoh and over MAVLink in the same run.

    python -m bench.zenoh_loop [--rates 250,1000] [--duration 3] [--output rates]

For each link and each control rate, one hover mission in real time (``bench.link_loop.fly``, whose docstring
lists the figures). Prints one JSON object with the runs and ``zenoh_vs_mavlink``: the Zenoh figure divided by the
MAVLink one, per rate (targets over Zenoh at 250 Hz: p50 <= 150 us, p99 <= 1000 us, late < 0.005).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from bench.link_loop import CONFIG, fly, ratios


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.zenoh_loop", description=__doc__.split("\n")[0])
    ap.add_argument("--rates", default="250,1000", help="control rates [Hz], comma-separated")
    ap.add_argument("--duration", type=float, default=3.0, help="hover scenario length [s]")
    ap.add_argument("--output", default="rates", choices=("rates", "torque-thrust", "motors"))
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",")]
    out: dict[str, Any] = {"output": args.output, "config": str(CONFIG.name), "runs": {}, "zenoh_vs_mavlink": {}}
    links = ("zenoh", "mavlink") if args.output == "rates" else ("zenoh",)
    for rate in rates:
        for link in links:
            out["runs"][f"{link}_{rate:g}"] = fly(link, rate, args.duration, args.output)
        if len(links) == 2:
            runs = out["runs"]
            out["zenoh_vs_mavlink"][f"{rate:g}"] = ratios(runs[f"zenoh_{rate:g}"], runs[f"mavlink_{rate:g}"])
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
