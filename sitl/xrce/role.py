"""``python -m sitl autopilot --link xrce``: the autopilot role speaking DDS-XRCE like PX4's uXRCE-DDS client.

The shell around :class:`~sitl.xrce.client.XrceClient` (the protocol) and
:class:`~sitl.uorb.autopilot.UorbAutopilot` (PX4's behaviour): one UDP socket on an ephemeral port sending to
the agent (``--agent``, default 127.0.0.1:8888 as PX4 SITL), or with ``--serial`` a serial line in Micro
XRCE-DDS's serial framing (sitl.serial_line), the run loops and the ready line. Each time a
session runs it prints one line, e.g. ``xrce: session with the agent at 127.0.0.1:8888 (key 1, PX4 main,
namespace none), system 1, ...``. PX4's clock is the simulated one; its samples reach the agent in the
agent's clock through time sync.

Time: real time by default (physics at physics_rate_hz paced by the wall clock). With ``--lockstep`` the clock
advances one control period (1/--rate) per received set point message (actuator_motors,
vehicle_torque_setpoint, vehicle_rates_setpoint), vehicle_odometry goes out once per period, and while the clock
stands still vehicle_status still goes out every wall second; ``--lockstep-idle S`` lets the clock run after S
wall seconds without a set point. vehicle_command is handled at the commander's 100 Hz on the wall clock.
"""

from __future__ import annotations

import argparse
import select
import signal
import socket
import sys
import threading
import time
from types import FrameType
from typing import Any

from sitl.autopilot.config import AutopilotConfig
from sitl.autopilot.estimation import attach_estimator
from sitl.config import VehicleParams
from sitl.realtime_pacer import RealTimePacer
from sitl.serial_line import FramedLine, SerialLine
from sitl.uorb.autopilot import UorbAutopilot
from sitl.uorb.telemetry import XRCE_RATES
from sitl.xrce.client import Phase, XrceClient
from sitl.xrce.entities import plan

__all__ = ["COMMANDER_PERIOD", "XrceRole", "run"]

COMMANDER_PERIOD = 0.01
"""[s] PX4's commander cycle (100 Hz): how often queued vehicle_commands are handled."""
_POLL = 0.002  # [s] wall: the longest wait between client polls (time sync runs at 83 Hz)
_DRAIN = 256


def _err(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


class XrceRole:
    """The autopilot, its client and its socket (one per process); also usable in-process by tests."""

    def __init__(
        self, args: argparse.Namespace, params: VehicleParams, config: AutopilotConfig, line: SerialLine | None = None
    ) -> None:
        self.args = args
        self.stop = threading.Event()
        self.sock: Any
        if line is not None:  # --serial: Micro XRCE-DDS's serial framing to the agent on the other end
            self.sock = FramedLine(line)
            self.agent: tuple[str, int] = (line.name, line.baud)
        else:
            self.agent = args.agent
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind(("0.0.0.0" if args.agent[0] not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
            self.sock.setblocking(False)
        self.core = UorbAutopilot(
            params, self.publish, XRCE_RATES, sysid=args.sysid, config=config, control_rate_hz=args.rate,
            land_detector=args.land_detector or "px4", distance_sensor=args.distance_sensor,
        )  # fmt: skip
        self.core.uorb_telemetry.per_step = args.lockstep
        self.truth_log = attach_estimator(self.core, args)
        entities = plan(args.px4_version, args.instance, args.namespace)
        self.client = XrceClient(entities, self.on_sample, client_key=args.instance + 1,
                                 seq_start=args.xrce_seq_start, converged_samples=args.xrce_sync_samples,
                                 report=_err)  # fmt: skip
        self.ticks = 0
        self.send_errors = 0
        self.last_status_wall = 0.0
        self.next_command_wall = 0.0
        self._announced = 0
        self.deadline = time.monotonic() + args.max_wall if args.max_wall > 0 else None

    # -- plumbing -------------------------------------------------------------------------------------------
    def px4_ns(self) -> int:
        return round(self.core.t * 1e9)

    def send(self, datagrams: list[bytes]) -> None:
        for d in datagrams:
            try:
                self.sock.sendto(d, self.agent)
            except OSError:
                self.send_errors += 1

    def publish(self, topic: str, fields: dict[str, Any]) -> None:
        """The autopilot's publish callback."""
        if topic == "/fmu/out/vehicle_status":
            self.last_status_wall = time.monotonic()
        self.send(self.client.publish(topic, fields, time.monotonic()))

    def on_sample(self, topic: str, fields: dict[str, Any]) -> None:
        if self.core.receive_fields(topic, fields):
            self.ticks += 1

    def stopping(self) -> bool:
        return self.stop.is_set() or (self.deadline is not None and time.monotonic() >= self.deadline)

    def pump(self, timeout: float) -> int:
        """Wait up to ``timeout`` [s] for datagrams, hand them to the client, poll it; returns the set point
        messages among them (lockstep ticks, not yet simulated)."""
        self.ticks = 0
        try:
            ready, _, _ = select.select([self.sock], [], [], max(timeout, 0.0))
        except (OSError, ValueError):
            ready = []
        for _ in range(_DRAIN if ready else 0):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP port unreachable: no agent yet
                continue
            if addr[1] != self.agent[1]:
                self.client.count("datagram from another address (ignored)", f"{addr[0]}:{addr[1]}")
                continue
            self.send(self.client.receive(data, time.monotonic(), self.px4_ns()))
        now = time.monotonic()
        self.send(self.client.poll(now, self.px4_ns()))
        self._announce()
        if now >= self.next_command_wall:
            if self.core.pending:
                self.core.process_commands()
            self.next_command_wall = max(self.next_command_wall + COMMANDER_PERIOD, now)
        return self.ticks

    def _announce(self) -> None:
        c = self.client
        if c.phase is Phase.RUNNING and self._announced < c.sessions:
            self._announced = c.sessions
            a = self.args
            _err(f"xrce: session with the agent at {self.agent[0]}:{self.agent[1]} (key {a.instance + 1}, PX4 "
                 f"{a.px4_version}, namespace {c.plan.namespace or 'none'}), system {a.sysid}, "
                 f"{'lockstep' if a.lockstep else 'realtime'}, time offset {c.offset_us} us")  # fmt: skip

    # -- loops ----------------------------------------------------------------------------------------------
    def run_realtime(self) -> None:
        core = self.core
        pacer = RealTimePacer(core)
        while not self.stopping():
            if self.args.max_sim_time > 0 and core.t >= self.args.max_sim_time:
                return
            pacer.catch_up()
            self.pump(min(pacer.wait(), _POLL))

    def run_lockstep(self) -> None:
        core = self.core
        telemetry = core.uorb_telemetry
        dt = core.dt
        idle = self.args.lockstep_idle
        last_tick_wall = time.monotonic()
        free_since: tuple[float, float] | None = None
        telemetry.update()
        telemetry.emit_step()
        while not self.stopping():
            if self.args.max_sim_time > 0 and core.t >= self.args.max_sim_time:
                return
            ticks = self.pump(_POLL)
            for _ in range(ticks):
                core.tick()
            now = time.monotonic()
            if ticks:
                last_tick_wall, free_since = now, None
                telemetry.per_step = True
            if idle > 0 and now - last_tick_wall >= idle:
                if free_since is None:
                    free_since = (now, core.t)
                    telemetry.per_step = False
                due = free_since[1] + (now - free_since[0])
                budget = 0
                while core.t + 0.5 * dt <= due and budget < 50:
                    core.step()
                    budget += 1
            if time.monotonic() - self.last_status_wall >= 1.0:
                telemetry.emit_status()  # the clock may stand still: keep the link visibly alive

    def close(self) -> None:
        self.sock.close()


def run(
    args: argparse.Namespace, params: VehicleParams, config: AutopilotConfig, line: SerialLine | None = None
) -> int:
    """``--link xrce``: ping the agent (over UDP, or on ``line``), connect, fly until SIGTERM/SIGINT or a limit."""
    role = XrceRole(args, params, config, line)

    def _stop(_signum: int, _frame: FrameType | None) -> None:
        role.stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    _err(f"xrce: pinging the agent at {role.agent[0]}:{role.agent[1]} (PX4 {args.px4_version} client, "
         f"key {args.instance + 1})")  # fmt: skip
    try:
        if args.lockstep:
            role.run_lockstep()
        else:
            role.run_realtime()
    finally:
        role.close()
        if role.truth_log is not None:
            role.truth_log.close()
        counters = {**role.core.counters, **role.client.counters}
        if role.send_errors:
            counters["datagrams not sent"] = role.send_errors
        if line is not None and line.dropped_frames:
            counters["serial frames dropped (line full)"] = line.dropped_frames
        if counters:
            _err("sitl autopilot: counted " + ", ".join(f"{k}: {v}" for k, v in sorted(counters.items())))
    return 0
