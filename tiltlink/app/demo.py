"""``tiltlink demo``: the built-in SITL as a subprocess on loopback, the error-recovery manoeuvre (Sec. VI-B1:
2 m x step and 0 -> 135 deg yaw step) with the tilt-prioritized law through MAVLink, a recorded log and a short
summary. Lockstep by default (``--realtime``: paced by the wall clock).

``--output motors`` (default) talks HIL to ``python -m sitl sim``; ``torque-thrust`` and ``rates`` start
``python -m sitl autopilot`` with the px4-1.13 / px4-1.14 profile and fly through the offboard handshake.
``--link zenoh`` starts the autopilot role with its Zenoh bridge instead (PX4 main) and flies any of the three
outputs to it as PX4 takes them over Zenoh (actuator_motors, thrust + torque, rates) through a Zenoh router that
this process runs. ``--link xrce`` starts the autopilot role as PX4's uXRCE-DDS client of this process, the agent,
on a free UDP port (the same three outputs; PX4's land detector runs in the SITL). ``--signing`` (rates,
torque-thrust) signs the MAVLink link both ways with a fresh random key in a temporary file. The subprocess is
always stopped by its PID.
"""

from __future__ import annotations

import argparse
import os
import secrets
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

from tiltlink.app.console import err
from tiltlink.app.flight import fly
from tiltlink.bridge.options import BridgeOptions
from tiltlink.control.config import ConfigError, load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.data import DEFAULT_CONFIG
from tiltlink.experiments.sitl_process import SitlProcess, free_tcp_port, free_udp_port


def run_demo(args: argparse.Namespace, argv: Sequence[str]) -> int:
    try:
        config = load_config(args.config or DEFAULT_CONFIG)
    except (ConfigError, OSError) as exc:
        err(f"config: {exc}")
        return 2
    config_path = config.path  # absolute: the SITL runs in another directory
    output = args.output or "motors"
    zenoh = args.link == "zenoh"
    xrce = args.link == "xrce"
    if args.signing and (zenoh or xrce or output == "motors"):
        err("--signing is MAVLink signing with the SITL's autopilot role: use --output rates or torque-thrust")
        return 2
    rate = args.rate or (1000.0 if output == "motors" and not (zenoh or xrce) else 250.0)
    lockstep = not args.realtime
    if zenoh:
        # the SITL plays PX4 with its Zenoh bridge, a client of the router that this process embeds (as tiltlink
        # does when nothing answers at the locator); it retries every 0.2 s until the router is up
        router_port = free_tcp_port()
        sitl_argv = ["autopilot", "--link", "zenoh", "--config", config_path, "--connect",
                     f"tcp/127.0.0.1:{router_port}", "--retry", "0.2", "--rate", f"{rate:g}"]  # fmt: skip
        if lockstep:
            sitl_argv.append("--lockstep")
        connect = f"zenoh:tcp/127.0.0.1:{router_port}"
    elif xrce:
        # the SITL plays PX4's uXRCE-DDS client pinging this process, its agent, every 2 s until it answers
        agent_port = free_udp_port()
        sitl_argv = ["autopilot", "--link", "xrce", "--config", config_path, "--agent", f"127.0.0.1:{agent_port}",
                     "--rate", f"{rate:g}"]  # fmt: skip
        if lockstep:
            sitl_argv.append("--lockstep")
        connect = f"xrce:udp:127.0.0.1:{agent_port}"
    elif output == "motors":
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
        if lockstep:
            sitl_argv.append("--lockstep")
        connect = f"udpin:127.0.0.1:{bridge_port}"
    scenario = make_scenario("step")
    mission = Mission(scenario)
    options = ControllerOptions(
        law=args.law, allocation=args.allocation, position_integral=args.position_integral == "on"
    )
    controller = Controller(config, options)
    t0 = time.monotonic()
    key_file = None
    signing_key = None
    if args.signing:  # a fresh key, readable by us only, given to the SITL in a file and to the bridge as bytes
        signing_key = secrets.token_bytes(32)
        fd, key_file = tempfile.mkstemp(prefix="tiltlink-key-", suffix=".txt")
        with os.fdopen(fd, "w") as f:
            f.write(signing_key.hex() + "\n")
        sitl_argv += ["--signing-key", key_file]
    sitl = SitlProcess(sitl_argv)
    try:
        if not (zenoh or xrce):  # the SITL's uORB roles need our router / agent first: the bridge waits for them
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
            lockstep=lockstep,
            law=args.law,
            allocation=args.allocation,
            max_age=args.max_age,
            max_position_age=args.max_position_age,
            grace=args.grace,
            heartbeat_timeout=20.0 if xrce else 10.0,  # PX4's client syncs its clock for 6 s before its topics
            signing_key=signing_key,
        )
        extra: dict[str, Any] = {"sitl": " ".join(sitl_argv)}
        code = fly(opts, config, controller, mission, args, argv, extra, log_name="demo")
    finally:
        sitl.stop()
        if key_file is not None:
            os.unlink(key_file)
    if code != 0 and sitl.lines:
        print("SITL output (last lines):\n  " + "\n  ".join(sitl.lines[-8:]), file=sys.stderr)
    if not args.quiet:
        print(f"tiltlink: demo finished in {time.monotonic() - t0:.1f} s wall", file=sys.stderr)
    return code


__all__ = ["run_demo"]
