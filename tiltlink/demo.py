"""``tiltlink demo``: the built-in SITL as a subprocess on loopback, the error-recovery manoeuvre (Sec. VI-B1:
2 m x step and 0 -> 135 deg yaw step) with the tilt-prioritized law through MAVLink, a recorded log and a short
summary. Lockstep by default (``--realtime``: paced by the wall clock).

``--output motors`` (default) talks HIL to ``python -m sitl sim``; ``torque-thrust`` and ``rates`` start
``python -m sitl autopilot`` with the px4-1.13 / px4-1.14 profile and fly through the offboard handshake.
The subprocess is always stopped by its PID.
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONFIG = ROOT / "configs" / "hummingbird.toml"
_PORT_RE = re.compile(r"(?:listening on|bound to|port)[^0-9]*(?:[\d.]+:)?(\d{2,5})")


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class SitlProcess:
    """``python -m sitl ROLE ...`` as a child; ``port`` is read from its first stderr line that names one."""

    def __init__(self, argv: Sequence[str], cwd: Path = ROOT) -> None:
        env = dict(os.environ)
        env["PYTHONPATH"] = str(cwd) + os.pathsep + env.get("PYTHONPATH", "")
        self.argv = [sys.executable, "-m", "sitl", *argv]
        self.proc = subprocess.Popen(
            self.argv,
            cwd=str(cwd),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # Ctrl-C reaches only the bridge, which lands, then stops the SITL by PID
        )
        self.lines: list[str] = []
        self.port: int | None = None
        self._ready = threading.Event()
        self._reader = threading.Thread(target=self._read, name="sitl-stderr", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line.rstrip())
            if self.port is None:
                m = _PORT_RE.search(line)
                if m:
                    self.port = int(m.group(1))
                    self._ready.set()
        self._ready.set()

    def wait_ready(self, timeout: float = 10.0) -> int:
        """The bound port; raises RuntimeError with the child's output if it does not come up."""
        self._ready.wait(timeout)
        if self.port is None:
            self.stop()
            tail = "\n  ".join(self.lines[-5:]) or "(no output)"
            raise RuntimeError(f"the SITL did not report its port within {timeout:g} s:\n  {tail}")
        return self.port

    def stop(self, timeout: float = 3.0) -> int | None:
        """Terminate the child by PID (SIGTERM, then SIGKILL); returns its exit code."""
        p = self.proc
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout)
        self._reader.join(1.0)
        return p.returncode

    def __enter__(self) -> SitlProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def run_demo(args: argparse.Namespace, argv: Sequence[str]) -> int:
    from tiltlink.bridge import BridgeOptions
    from tiltlink.cli import _err, fly
    from tiltlink.config import ConfigError, load_config
    from tiltlink.controller import Controller, ControllerOptions, VehicleState
    from tiltlink.reference import Mission, Reference, make_scenario

    config_path = args.config or str(DEFAULT_CONFIG)
    try:
        config = load_config(config_path)
    except (ConfigError, OSError) as exc:
        _err(f"config: {exc}")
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
            _err(str(exc))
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
        code = fly(opts, config, controller, mission, VehicleState, Reference, args, argv, extra, log_name="demo")
    finally:
        sitl.stop()
    if code != 0 and sitl.lines:
        print("SITL output (last lines):\n  " + "\n  ".join(sitl.lines[-8:]), file=sys.stderr)
    if not args.quiet:
        print(f"tiltlink: demo finished in {time.monotonic() - t0:.1f} s wall", file=sys.stderr)
    return code


__all__ = ["SitlProcess", "free_udp_port", "run_demo"]
