"""A running ``python -m sitl autopilot --lockstep`` (started on a free port, ``--port 0``) and a raw pymavlink UDP
client talking to it, with the steps its tests share (`last_of`, `arm_offboard`); ``stop()`` stops the process by
its PID (SIGTERM, then SIGKILL) and returns its stderr.

Its tests are about the protocol and the SITL's own behaviour (streams, modes, its rate loop) and compare the
telemetry with exact values, so the SITL reports the true state (``--estimator ideal``) unless ``extra`` names
an estimator."""

from __future__ import annotations

import math
import os
import re
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

from tests.harness.paths import CONFIGS, ROOT
from tiltlink.wire.mavlink import mavlink

SIH = CONFIGS / "sih_quadx.toml"
PERIOD = 0.004  # default --rate 250 Hz
HOVER = 1.0 * 9.81 / (4 * 5.0)  # SIH quad-x: m g / (n u_max)


class AutopilotProcess:
    """A running ``python -m sitl autopilot`` and a UDP client talking to it."""

    def __init__(self, *extra: str) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", 0))
        client_port = self.sock.getsockname()[1]
        cmd = [sys.executable, "-m", "sitl", "autopilot", "--config", str(SIH), "--port", "0",
               "--peer", f"127.0.0.1:{client_port}", "--lockstep", *extra]  # fmt: skip
        if "--estimator" not in extra:
            cmd += ["--estimator", "ideal"]
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
        assert self.proc.stderr is not None
        line = self.proc.stderr.readline()
        m = re.search(r"ready port=(\d+)", line)
        assert m, f"autopilot did not start: {line!r}"
        self.addr = ("127.0.0.1", int(m.group(1)))
        self.enc = mavlink.MAVLink(self, srcSystem=255, srcComponent=190)
        self.dec = mavlink.MAVLink(None)
        self.dec.robust_parsing = True
        self.inbox: list[Any] = []
        self.last_ms = -1
        self.tick_count = 0
        self.t0_ms: int | None = None
        self.last_pos: Any = None

    # pymavlink file interface
    def write(self, buf: bytes) -> None:
        self.sock.sendto(buf, self.addr)

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def stop(self) -> str:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        self.sock.close()
        assert self.proc.stderr is not None
        return self.proc.stderr.read()

    # receiving
    def poll(self, timeout: float = 0.0) -> list[Any]:
        got: list[Any] = []
        end = time.monotonic() + timeout
        while True:
            r, _, _ = select.select([self.sock], [], [], max(0.0, end - time.monotonic()))
            if not r:
                break
            data = self.sock.recv(65535)
            for msg in self.dec.parse_buffer(data) or []:
                if msg.get_type() == "ATTITUDE":
                    self.last_ms = msg.time_boot_ms
                elif msg.get_type() == "LOCAL_POSITION_NED":
                    self.last_pos = msg
                got.append(msg)
            end = min(end, time.monotonic() + 0.0)  # keep draining what is already there
        self.inbox.extend(got)
        return got

    def wait_for(self, pred: Callable[[Any], bool], timeout: float = 3.0) -> Any:
        end = time.monotonic() + timeout
        for msg in self.inbox:
            if pred(msg):
                self.inbox.remove(msg)
                return msg
        while time.monotonic() < end:
            for msg in self.poll(0.05):
                if pred(msg):
                    self.inbox.remove(msg)
                    return msg
        raise AssertionError("timed out waiting for a message")

    def clear(self) -> None:
        self.poll(0.0)
        self.inbox.clear()

    # commands
    def command(self, cmd: int, *params: float, target: int = 1, wait: bool = True) -> int | None:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.inbox = [m for m in self.inbox if m.get_type() != "COMMAND_ACK"]
        self.enc.command_long_send(target, 1, cmd, 0, *p)
        if not wait:
            return None
        ack = self.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
        return int(ack.result)

    def heartbeat_now(self) -> Any:
        self.inbox = [m for m in self.inbox if m.get_type() != "HEARTBEAT"]
        assert self.command(512, 0) == 0  # REQUEST_MESSAGE(HEARTBEAT)
        return self.wait_for(lambda m: m.get_type() == "HEARTBEAT")

    # lockstep flying
    def fly(self, seconds: float, setpoint: Callable[[], None], ticks: bool = True) -> list[Any]:
        """Send one setpoint per control period for ``seconds`` of simulated time; returns the telemetry.

        ``ticks`` False: setpoints that do not move the clock (not addressed to this vehicle).
        """
        if self.t0_ms is None:
            self.heartbeat_now()
        n = round(seconds / PERIOD)
        got: list[Any] = []
        for k in range(n):
            setpoint()
            if not ticks:
                continue
            self.tick_count += 1
            if k % 20 == 19 or k == n - 1:
                goal = int(self.tick_count * PERIOD * 1000) - 10  # ATTITUDE at 100 Hz
                end = time.monotonic() + 5.0
                while self.last_ms < goal:
                    got += self.poll(0.05)
                    assert time.monotonic() < end, "autopilot fell out of lockstep"
        got += self.poll(0.02)
        self.inbox = [m for m in self.inbox if m.get_type() in ("COMMAND_ACK", "STATUSTEXT", "HEARTBEAT")]
        return got

    def rates(self, r: tuple[float, float, float] = (0.0, 0.0, 0.0), thrust: float = HOVER, **kw: Any) -> None:
        self.enc.set_attitude_target_send(0, kw.get("target", 1), 1, 128, [1, 0, 0, 0], *r, thrust)

    def attitude(self, q: list[float], thrust: float = HOVER) -> None:
        self.enc.set_attitude_target_send(0, 1, 1, 7, q, 0.0, 0.0, 0.0, thrust)

    def nan_setpoint(self) -> None:
        self.enc.set_attitude_target_send(0, 1, 1, 128, [1, 0, 0, 0], math.nan, 0.0, 0.0, 0.5)

    def actuators(self, controls: list[float]) -> None:
        self.enc.set_actuator_control_target_send(0, 0, 1, 1, [*controls, 0, 0, 0, 0])


def last_of(msgs: list[Any], mtype: str) -> Any:
    found = [m for m in msgs if m.get_type() == mtype]
    assert found, f"no {mtype} received"
    return found[-1]


def arm_offboard(ap: AutopilotProcess, setpoint: Callable[[], None]) -> None:
    ap.fly(0.3, setpoint)
    assert ap.command(176, 1, 6, 0) == 0
    assert ap.command(400, 1) == 0
