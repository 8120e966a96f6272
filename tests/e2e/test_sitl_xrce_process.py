"""The SITL's PX4 uXRCE-DDS client (sitl.xrce) driven by a scripted agent (tests/xrce_scripted_agent.py), in
process with a scripted clock; PX4's land detector (sitl.px4.land_detector) in the uORB autopilot; and one e2e
run of ``python -m sitl autopilot --link xrce``."""

from __future__ import annotations

import math
import os
import select
import signal
import subprocess
import sys
import time

import pytest

from sitl.config import load_vehicle
from tests.harness.paths import ROOT
from tests.harness.xrce_scripted_agent import ScriptedAgent, free_udp_socket
from tiltlink.wire import uorb

SIH = load_vehicle(ROOT / "configs" / "sih_quadx.toml")
NAN = math.nan


@pytest.mark.e2e
def test_the_process_connects_and_streams_telemetry_to_a_scripted_agent() -> None:
    sock, port = free_udp_socket()
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl", "autopilot", "--link", "xrce", "--agent", f"127.0.0.1:{port}",
         "--max-wall", "60"], cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    agent = ScriptedAgent()
    try:
        deadline = time.monotonic() + 45.0
        while time.monotonic() < deadline:
            if not select.select([sock], [], [], 0.2)[0]:
                continue
            data, addr = sock.recvfrom(65535)
            for answer in agent.receive(data):
                sock.sendto(answer, addr)
            if sum(1 for name, _, _ in agent.writes if name.endswith("/vehicle_odometry")) >= 20:
                break
        odometry = [b for name, b, _ in agent.writes if name == "rt/fmu/out/vehicle_odometry"]
        assert len(odometry) >= 20, (agent.topic_names(), agent.timestamps)
        assert agent.timestamps >= 500
        q = uorb.layout("VehicleOdometry", "main").decode_body(odometry[-1])["q"]
        assert q[0] == pytest.approx(1.0, abs=1e-3)  # level on the ground
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
        sock.close()
    assert "xrce: session with the agent at 127.0.0.1" in (proc.stderr.read() if proc.stderr else "")
