"""The bridge against the SITL's PX4 roles in real time, over Zenoh and over MAVLink in the same run.

    python -m bench.zenoh_loop [--rates 250,1000] [--duration 3] [--output rates]

For each link (``zenoh``: ``python -m sitl autopilot --link zenoh`` as a client of the router the bridge embeds;
``mavlink``: ``python -m sitl autopilot --profile px4-1.14`` on UDP) and each control rate, one hover mission in
real time (timer-driven, as against a real PX4). Prints one JSON object with, per run:

- ``latency_us_p50`` / ``p99``: from the bridge's wake-up with the newest telemetry to its set point leaving
  (``send`` returned) [us] (targets over Zenoh at 250 Hz: <= 150 / <= 1000);
- ``late_fraction``: control cycles more than one period late (target < 0.005 at 250 Hz);
- ``telemetry_age_us_p50``: age of the attitude sample a set point was computed from, at the send [us];
- ``msgs_in_per_s`` / ``msgs_out_per_s``: messages received (all topics / MAVLink messages) and sent, per s;
- ``bridge_cpu_percent`` / ``sitl_cpu_percent``: CPU time per wall time of each process over the whole run;

and ``zenoh_vs_mavlink``: the Zenoh figure divided by the MAVLink one, per rate. The machine's load matters:
compare only within one run.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_tcp_port, free_udp_port
from tiltlink.link.factory import make_link
from tiltlink.log.stats import percentile

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "sih_quadx.toml"


def _cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of a process so far (Linux /proc), NaN elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


class AgeMeter:
    """How old the bridge's newest attitude sample is at each set point [s]."""

    def __init__(self) -> None:
        self.ages: list[float] = []


def fly(link: str, rate: float, duration: float, output: str) -> dict[str, Any]:
    cfg = load_config(CONFIG)
    if link == "zenoh":
        port = free_tcp_port()
        argv = ["autopilot", "--link", "zenoh", "--config", str(CONFIG), "--connect", f"tcp/127.0.0.1:{port}",
                "--retry", "0.2", "--rate", f"{rate:g}"]  # fmt: skip
        url = f"zenoh:tcp/127.0.0.1:{port}"
    else:
        port = free_udp_port()
        argv = ["autopilot", "--config", str(CONFIG), "--profile", "px4-1.14", "--port", "0",
                "--peer", f"127.0.0.1:{port}", "--rate", f"{rate:g}"]  # fmt: skip
        url = f"udpin:127.0.0.1:{port}"
    opts = BridgeOptions(output=output, connect=url, rate=rate, lockstep=False, heartbeat_timeout=20.0)
    mission = Mission(make_scenario("hover", duration=duration), takeoff=1.0, settle=0.5, land=1.0)
    meter = AgeMeter()

    def connect() -> Any:
        vehicle = make_link(opts, cfg.geometry)
        send = vehicle.send_setpoint
        tel = vehicle.telemetry

        def counted(commands: tuple[float, ...], time_usec: int, armed: bool) -> None:
            send(commands, time_usec, armed)
            meter.ages.append(time.monotonic() - tel.arr_att)

        vehicle.send_setpoint = counted  # type: ignore[method-assign]
        return vehicle

    sitl = SitlProcess(argv)
    t0, cpu0 = time.monotonic(), time.process_time()
    try:
        if link == "mavlink":
            sitl.wait_ready()
        bridge = Bridge(opts, connect, Controller(cfg), mission, say=lambda s: None)
        stats = bridge.run()
        wall = time.monotonic() - t0
        sitl_cpu = _cpu_seconds(sitl.proc.pid)
        bridge_cpu = time.process_time() - cpu0
        received = sum(bridge.link.rates(min_count=2).values())
    finally:
        sitl.stop()
    s = stats.summary()
    ages = [a for a in meter.ages if a < 1.0]
    return {
        "latency_us_p50": s["latency_us_p50"],
        "latency_us_p99": s["latency_us_p99"],
        "late_fraction": s["late_fraction"],
        "telemetry_age_us_p50": round((percentile(ages, 50) or 0.0) * 1e6, 1),
        "control_cycles": s["control_cycles"],
        "msgs_in_per_s": round(received, 1),
        "msgs_out_per_s": round(bridge.link.sent / max(wall, 1e-9), 1),
        "bridge_cpu_percent": round(100.0 * bridge_cpu / wall, 1),
        "sitl_cpu_percent": round(100.0 * sitl_cpu / wall, 1),
        "final_pos_err_m": s["final_pos_err_m"],
        "sitl": "python -m sitl " + " ".join(argv),
    }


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
            z, m = out["runs"][f"zenoh_{rate:g}"], out["runs"][f"mavlink_{rate:g}"]
            out["zenoh_vs_mavlink"][f"{rate:g}"] = {
                k: round(z[k] / m[k], 2) if z[k] and m[k] else None
                for k in ("latency_us_p50", "latency_us_p99", "bridge_cpu_percent", "sitl_cpu_percent")
            }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
