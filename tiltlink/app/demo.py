"""``tiltlink demo``: the built-in SITL as a subprocess on loopback, the error-recovery manoeuvre (Sec. VI-B1:
2 m x step and 0 -> 135 deg yaw step) with the tilt-prioritized law through MAVLink, a recorded log and a short
summary. Lockstep by default (``--realtime``: paced by the wall clock).

``--output motors`` (default) talks HIL to ``python -m sitl sim``; ``torque-thrust`` and ``rates`` start
``python -m sitl autopilot`` with the px4-1.13 / px4-1.14 profile and fly through the offboard handshake.
The subprocess is always stopped by its PID.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from typing import Any

from tiltlink.app.console import err
from tiltlink.app.flight import fly
from tiltlink.bridge.options import BridgeOptions
from tiltlink.control.config import ConfigError, load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.reference import Mission, make_scenario
from tiltlink.experiments.sitl_process import ROOT, SitlProcess, free_udp_port

DEFAULT_CONFIG = ROOT / "configs" / "hummingbird.toml"


def run_demo(args: argparse.Namespace, argv: Sequence[str]) -> int:
    config_path = args.config or str(DEFAULT_CONFIG)
    try:
        config = load_config(config_path)
    except (ConfigError, OSError) as exc:
        err(f"config: {exc}")
        return 2
    output = args.output or "motors"
    rate = args.rate or (1000.0 if output == "motors" else 250.0)
    if output == "motors":
        sitl_argv = ["sim", "--config", config_path, "--port", "0", "--rate", f"{rate:g}", "--max-wall", "120"]
        if args.realtime:
            sitl_argv.append("--realtime")
        connect = None
    else:
        bridge_port = free_udp_port()
        profile = "px4-1.13" if output == "torque-thrust" else "px4-1.14"
        sitl_argv = [
            "autopilot",
            "--config",
            config_path,
            "--profile",
            profile,
            "--port",
            "0",
            "--peer",
            f"127.0.0.1:{bridge_port}",
            "--rate",
            f"{rate:g}",
        ]
        if not args.realtime:
            sitl_argv.append("--lockstep")
        connect = f"udpin:127.0.0.1:{bridge_port}"
    scenario = make_scenario("step")
    mission = Mission(scenario)
    controller = Controller(config, ControllerOptions(law=args.law, allocation=args.allocation))
    t0 = time.monotonic()
    sitl = SitlProcess(sitl_argv)
    try:
        try:
            port = sitl.wait_ready()
        except RuntimeError as exc:
            err(str(exc))
            return 3
        if output == "motors":
            connect = f"tcp:127.0.0.1:{port}"
        opts = BridgeOptions(
            output=output,
            connect=connect,
            rate=rate,
            lockstep=not args.realtime,
            law=args.law,
            allocation=args.allocation,
            max_age=args.max_age,
            grace=args.grace,
            heartbeat_timeout=10.0,
        )
        extra: dict[str, Any] = {"sitl": " ".join(sitl_argv)}
        code = fly(opts, config, controller, mission, args, argv, extra, log_name="demo")
    finally:
        sitl.stop()
    if code != 0 and sitl.lines:
        print("SITL output (last lines):\n  " + "\n  ".join(sitl.lines[-8:]), file=sys.stderr)
    if not args.quiet:
        print(f"tiltlink: demo finished in {time.monotonic() - t0:.1f} s wall", file=sys.stderr)
    return code


__all__ = ["run_demo"]
