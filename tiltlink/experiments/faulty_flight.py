"""One real-time flight of ``tiltlink run`` against ``python -m sitl autopilot`` through the ``FaultProxy``.

``faulty_flight(down=Faults(...), up=Faults(...), blackout=(after_s, duration_s))`` starts the SITL autopilot (a
free port, sending to the proxy), the proxy (in this process, on a thread) and ``tiltlink run --output rates
--realtime`` listening behind the proxy; a blackout starts ``after_s`` seconds after the bridge says it is
flying. The SITL reports the true state (``--estimator ideal``, as the paper's motion-capture state), so a
flight's numbers show the faults, not an estimator's errors. Both processes are stopped by their PID whatever
happens. Returns a ``FlightResult``: exit code, the bridge's summary (its JSON line), its stderr lines, and the
proxy's counts.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tiltlink.data import CONFIGS_DIR
from tiltlink.experiments.fault_proxy import FaultProxy, Faults
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port

__all__ = ["FlightResult", "faulty_flight"]

ROOT = Path(__file__).resolve().parents[2]
CONFIG = CONFIGS_DIR / "hummingbird.toml"


@dataclass
class FlightResult:
    code: int
    summary: dict[str, Any]
    stderr: list[str]
    proxy: dict[str, dict[str, int]]
    sitl: list[str] = field(default_factory=list)

    @property
    def final_error(self) -> float:
        e = self.summary.get("final_pos_err_m")
        return float("inf") if e is None else float(e)

    def flew(self, tol: float = 0.05) -> bool:
        """Completed: exit 0 and a final position error below ``tol`` [m]."""
        return self.code == 0 and self.final_error < tol


def faulty_flight(
    down: Faults | None = None,
    up: Faults | None = None,
    seed: int = 0,
    blackout: tuple[float, float] | None = None,
    hover: float = 2.0,
    takeoff: float = 1.0,
    bridge_args: Sequence[str] = (),
    sitl_args: Sequence[str] = (),
    timeout: float = 60.0,
    tap: Callable[[str, bytes], None] | None = None,
    during: Callable[[int, int], None] | None = None,
    dark: str = "both",
    linger: float = 0.0,
) -> FlightResult:
    """Fly one hover (``takeoff`` s up, 1 s settle, ``hover`` s, 1 s settle, 2 s land) through the proxy.

    ``tap(direction, datagram)``: sees every datagram the proxy gets; ``during(bridge_port, sitl_port)`` runs on a
    thread once the bridge says it is flying (a fuzzer, say). ``dark``: what the blackout drops, ``"both"`` ways or
    only ``"down"`` (telemetry lost, set points still reach the autopilot: what the safety gate's hold is for).
    ``linger`` [s]: the autopilot runs on this long after the bridge has ended (what it does with the last one)."""
    bridge_port = free_udp_port()
    proxy = FaultProxy(("127.0.0.1", 0), bridge_port, 0, down, up, seed)
    sitl = SitlProcess(["autopilot", "--config", str(CONFIG), "--port", "0", "--peer",
                        f"127.0.0.1:{proxy.vehicle_port}", "--rate", "250", "--estimator", "ideal",
                        *sitl_args])  # fmt: skip
    bridge: subprocess.Popen[str] | None = None
    lines: list[str] = []
    try:
        sitl_port = sitl.wait_ready()
        proxy.autopilot = ("127.0.0.1", sitl_port)
        proxy.tap = tap
        proxy.start()
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        argv = [sys.executable, "-m", "tiltlink.app.cli", "run", "--output", "rates", "--realtime", "--no-record",
                "--json",
                "--config", str(CONFIG), "--connect", f"udpin:127.0.0.1:{bridge_port}", "--scenario", "hover",
                "--scenario-option", f"duration={hover}", "--takeoff", str(takeoff), *bridge_args]  # fmt: skip
        bridge = subprocess.Popen(argv, cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)  # fmt: skip
        flying = threading.Event()

        def read_stderr() -> None:
            assert bridge is not None and bridge.stderr is not None
            for line in bridge.stderr:
                lines.append(line.rstrip())
                if re.search(r"armed; flying", line):
                    flying.set()

        reader = threading.Thread(target=read_stderr, daemon=True)
        reader.start()
        if blackout is not None:
            after, duration = blackout

            def black_out() -> None:
                if flying.wait(timeout) and bridge is not None and bridge.poll() is None:
                    time.sleep(after)
                    if dark == "down":
                        proxy.set_faults("down", Faults(loss=1.0))
                    else:
                        proxy.blackout(duration)

            threading.Thread(target=black_out, daemon=True).start()
        if during is not None:

            def run_during() -> None:
                if flying.wait(timeout) and bridge is not None and bridge.poll() is None:
                    during(bridge_port, sitl_port)

            threading.Thread(target=run_during, daemon=True).start()
        out_lines: list[str] = []
        out_reader = threading.Thread(target=lambda: out_lines.extend(bridge.stdout or ()), daemon=True)
        out_reader.start()
        try:
            bridge.wait(timeout)
        except subprocess.TimeoutExpired:
            bridge.kill()
            bridge.wait(3.0)
        reader.join(2.0)
        out_reader.join(2.0)
        out = "".join(out_lines)
        summary: dict[str, Any] = {}
        for line in reversed(out.splitlines()):
            if line.startswith("{"):
                summary = json.loads(line)
                break
        if linger > 0:
            time.sleep(linger)
        return FlightResult(bridge.returncode, summary, lines, proxy.report(), sitl.lines)
    finally:
        if bridge is not None and bridge.poll() is None:
            bridge.kill()
            bridge.wait(3.0)
        proxy.stop()
        sitl.stop()
