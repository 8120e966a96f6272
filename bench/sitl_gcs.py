"""What the ground-station work costs the SITL autopilot: ``python -m bench.sitl_gcs [--rounds N]``.

Prints one JSON object:

- ``core_step_us``: AutopilotCore.step [us] armed in OFFBOARD on body-rate setpoints (one every 4th physics
  step, as at 250 Hz), all default streams on, best of ``--rounds`` rounds of 2 000 steps (the per-physics-step
  path: commander, rate loop, mixer, RK4, telemetry scheduling and encoding into a discarding sink);
- ``param_list_s``: wall time from PARAM_REQUEST_LIST to the last PARAM_VALUE over UDP from a real-time
  ``python -m sitl autopilot`` (SIH quad-x), and ``param_values`` received (parameters + ``_HASH_CHECK``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from sitl.autopilot.config import load_vehicle_with_autopilot
from sitl.autopilot.core import AutopilotCore
from tiltlink.wire.mavlink import mavlink

ROOT = Path(__file__).resolve().parent.parent
SIH = ROOT / "configs" / "sih_quadx.toml"


class _Discard:
    def write(self, buf: bytes) -> None:
        pass


def core_step_us(rounds: int) -> float:
    params, ap = load_vehicle_with_autopilot(SIH)
    core = AutopilotCore(params, mavlink.MAVLink(_Discard(), 1, 1), "px4-1.14", ap)
    enc, dec = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None)

    def send(m: mavlink.MAVLink_message) -> None:
        core.handle(dec.parse_buffer(m.pack(enc))[0])

    sp = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, core.hover_thrust * 1.05)
    send(sp)
    send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
    send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    core.telemetry.start()
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for k in range(2000):
            if k % 4 == 0:
                send(sp)
            core.step()
        best = min(best, (time.perf_counter() - t0) / 2000)
    return best * 1e6


def param_list() -> tuple[float, int]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    sock.bind(("127.0.0.1", 0))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [sys.executable, "-m", "sitl", "autopilot", "--config", str(SIH), "--port", "0",
           "--peer", f"127.0.0.1:{sock.getsockname()[1]}", "--max-wall", "20"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        ready = re.search(r"ready port=(\d+)", proc.stderr.readline())
        assert ready
        addr = ("127.0.0.1", int(ready.group(1)))
        enc, dec = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None)
        time.sleep(0.5)
        sock.settimeout(2.0)
        t0 = time.perf_counter()
        sock.sendto(mavlink.MAVLink_param_request_list_message(1, 1).pack(enc), addr)
        n, last, count = 0, t0, None
        while count is None or n < count + 1:
            data = sock.recv(65535)
            for m in dec.parse_buffer(data) or []:
                if m.get_type() == "PARAM_VALUE":
                    n, last, count = n + 1, time.perf_counter(), m.param_count
        return last - t0, n
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)
        sock.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.sitl_gcs", description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=10, help="timed rounds of 2000 steps (default 10)")
    args = ap.parse_args(argv)
    seconds, values = param_list()
    print(json.dumps({"core_step_us": round(core_step_us(args.rounds), 1), "param_list_s": round(seconds, 4),
                      "param_values": values}))  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
