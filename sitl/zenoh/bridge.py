"""``python -m sitl autopilot --link zenoh``: the autopilot role speaking Zenoh like PX4's zenoh module.

The shell around :class:`~sitl.zenoh.autopilot.ZenohAutopilot`: the client session (sitl.zenoh.session), the
run loops and the ready line. Once the router answers it prints one line with the router's port, e.g.
``zenoh: client of the router at tcp/127.0.0.1:7447 (port 7447), domain 0, system 1``; the simulated clock
starts then.

``--fault silent-odometry``: vehicle_odometry's token and publisher are declared but no sample goes out, as on
PX4 main when its zenoh module starts before the estimator (sitl.zenoh.faults.FAULTS).

Time: real time by default (physics at physics_rate_hz paced by the wall clock). With ``--lockstep`` the clock
advances one control period (1/--rate) per received set point message (actuator_motors,
vehicle_torque_setpoint, vehicle_rates_setpoint) that answers the current step (a repeat, stamped with an
earlier step, only sends the step's odometry again: :meth:`~sitl.uorb.autopilot.UorbAutopilot.lockstep_tick`),
vehicle_odometry goes out once per period, and while the clock
stands still vehicle_status still goes out every wall second; ``--lockstep-idle S`` lets the clock run in real
time after S wall seconds without a set point, as over MAVLink. vehicle_command is handled at the commander's
100 Hz on the wall clock in both modes (acknowledged within about 10 ms).
"""

from __future__ import annotations

import argparse
import queue
import signal
import sys
import threading
import time
from types import FrameType
from typing import Any

from sitl.autopilot.config import AutopilotConfig
from sitl.autopilot.estimation import attach_estimator
from sitl.config import VehicleParams
from sitl.realtime_pacer import RealTimePacer
from sitl.zenoh.autopilot import ZenohAutopilot
from sitl.zenoh.faults import silent_topics
from sitl.zenoh.session import ZenohSession, locator_port
from tiltlink.wire.zenoh_names import ZENOH_INPUTS, ZENOH_OUTPUTS, gid_for
from tiltlink.wire.zenoh_names import ZenohTopic as Topic

__all__ = ["COMMANDER_PERIOD", "Role", "run"]

COMMANDER_PERIOD = 0.01
"""[s] PX4's commander cycle (100 Hz): how often queued vehicle_commands are handled."""
_CHECK_PERIOD = 0.1  # [s] wall: how often the router's presence is checked
_DRAIN = 512


def _err(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


class Role:
    """The autopilot, its session and its loops (one per process)."""

    def __init__(self, args: argparse.Namespace, params: VehicleParams, config: AutopilotConfig) -> None:
        self.args = args
        self.stop = threading.Event()
        outputs = [t for t in ZENOH_OUTPUTS if args.angular_velocity or t.name != "/fmu/out/vehicle_angular_velocity"]
        self.session = ZenohSession(
            args.connect, args.domain, gid_for(args.sysid), outputs, ZENOH_INPUTS, args.retry, _err, args.batch_size
        )
        self.core = ZenohAutopilot(params, self.publish, sysid=args.sysid, domain=args.domain, config=config,
                                   control_rate_hz=args.rate, angular_velocity=args.angular_velocity,
                                   land_detector=args.land_detector or "contact",
                                   distance_sensor=args.distance_sensor,
                                   silent=silent_topics(args.fault))  # fmt: skip
        self.core.zenoh_telemetry.per_step = args.lockstep
        self.truth_log = attach_estimator(self.core, args)
        self.last_status_wall = 0.0
        self.next_command_wall = 0.0
        self.next_check_wall = 0.0
        self.lost_at: float | None = None
        self.deadline = time.monotonic() + args.max_wall if args.max_wall > 0 else None
        self.setpoints = 0  # set point messages received (reported at exit)
        self.stalled = 0  # --stall-after: samples dropped since the stall
        self._stall_at: float | None = None  # wall time the --stall-after fault starts (set at the first arming)
        self._stall_said = False

    # -- plumbing -------------------------------------------------------------------------------------------
    def publish(self, topic: Topic, fields: dict[str, Any]) -> None:
        """The autopilot's publish callback: encode, then put with the attachment."""
        if topic.name == "/fmu/out/vehicle_status":
            self.last_status_wall = time.monotonic()
        self.session.put(topic, topic.layout.encode(fields), int(fields["timestamp"]))

    def stopping(self) -> bool:
        return self.stop.is_set() or (self.deadline is not None and time.monotonic() >= self.deadline)

    def drain(self, first: tuple[str, bytes] | None = None, tick: bool = False) -> int:
        """Hand the queued samples to the autopilot; returns the set point messages among them (each a lockstep
        tick, already simulated when ``tick``)."""
        ticks = 0
        item = first
        stalled = self.stall_started()
        for _ in range(_DRAIN):
            if item is None:
                try:
                    item = self.session.samples.get_nowait()
                except queue.Empty:
                    break
            if stalled:
                self.stalled += 1
            elif self.core.receive(*item):
                ticks += 1
                if tick:
                    self.core.lockstep_tick()
            item = None
        self.setpoints += ticks
        return ticks

    def stall_started(self) -> bool:
        """--stall-after: whether nothing from /fmu/in reaches the autopilot any more (from S s after arming)."""
        if self.args.stall_after <= 0:
            return False
        now = time.monotonic()
        if self._stall_at is None:
            if self.core.commander.armed:
                self._stall_at = now + self.args.stall_after
            return False
        if now < self._stall_at:
            return False
        if not self._stall_said:
            self._stall_said = True
            _err("zenoh: --stall-after: from now on nothing on /fmu/in reaches the autopilot")
        return True

    def housekeeping(self, now: float) -> None:
        """Commands at the commander's rate, and the router's presence."""
        if now >= self.next_command_wall:
            if self.core.pending:
                self.core.process_commands()
            self.next_command_wall = max(self.next_command_wall + COMMANDER_PERIOD, now)
        if now >= self.next_check_wall:
            self.next_check_wall = now + _CHECK_PERIOD
            present = self.session.router_present()
            if not present and self.lost_at is None:
                self.lost_at = now
                _err(f"zenoh: lost the router at {self.args.connect}; the session reconnects by itself "
                     f"(every {self.args.retry:g} s)")  # fmt: skip
            elif present and self.lost_at is not None:
                _err(f"zenoh: reconnected to the router at {self.args.connect} after {now - self.lost_at:.1f} s")
                self.lost_at = None

    def wait(self, timeout: float) -> tuple[str, bytes] | None:
        """The next sample, waiting up to ``timeout`` [s] (shortened to the next command cycle if one waits)."""
        if self.core.pending:
            timeout = min(timeout, max(0.0, self.next_command_wall - time.monotonic()))
        timeout = min(timeout, max(0.0, self.next_check_wall - time.monotonic()))
        try:
            return self.session.samples.get(timeout=max(timeout, 0.0))
        except queue.Empty:
            return None

    # -- loops ----------------------------------------------------------------------------------------------
    def run_realtime(self) -> None:
        core = self.core
        dt = core.dt
        pacer = RealTimePacer(core)
        while not self.stopping():
            if self.args.max_sim_time > 0 and core.t >= self.args.max_sim_time:
                return
            self.drain()
            pacer.catch_up()
            self.housekeeping(time.monotonic())
            item = self.wait(min(pacer.wait(), dt))
            if item is not None:
                self.drain(item)

    def run_lockstep(self) -> None:
        core = self.core
        telemetry = core.zenoh_telemetry
        dt = core.dt
        idle = self.args.lockstep_idle
        last_tick_wall = time.monotonic()
        free_since: tuple[float, float] | None = None  # (wall, sim) when the clock started running on its own
        while not self.stopping():
            if self.args.max_sim_time > 0 and core.t >= self.args.max_sim_time:
                return
            now = time.monotonic()
            timeout = max(0.0, 1.0 - (now - self.last_status_wall))
            if free_since is not None:
                timeout = min(timeout, dt)
            elif idle > 0:
                timeout = min(timeout, max(0.0, last_tick_wall + idle - now))
            item = self.wait(min(timeout, 0.2))
            if item is not None and self.drain(item, tick=True) > 0:
                last_tick_wall = time.monotonic()
                free_since = None
                telemetry.per_step = True
            now = time.monotonic()
            if idle > 0 and now - last_tick_wall >= idle:
                if free_since is None:
                    free_since = (now, core.t)
                    telemetry.per_step = False  # the clock runs by itself: odometry on its schedule again
                due = free_since[1] + (now - free_since[0])
                budget = 0
                while core.t + 0.5 * dt <= due and budget < 50:
                    core.step()
                    budget += 1
            self.housekeeping(now)
            if time.monotonic() - self.last_status_wall >= 1.0:
                telemetry.emit_status()  # the clock may stand still: keep the link visibly alive


def run(args: argparse.Namespace, params: VehicleParams, config: AutopilotConfig) -> int:
    """``--link zenoh``: connect, announce the router's port, fly until SIGTERM/SIGINT or a limit."""
    role = Role(args, params, config)

    def _stop(_signum: int, _frame: FrameType | None) -> None:
        role.stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    try:
        if not role.session.open(role.stop):
            return 0
        port = locator_port(args.connect)
        _err(f"zenoh: client of the router at {args.connect} (port {port}), domain {args.domain}, "
             f"system {args.sysid}, vehicle {params.name}, {'lockstep' if args.lockstep else 'realtime'}")  # fmt: skip
        if args.lockstep:
            role.core.zenoh_telemetry.emit_step()  # the state at t = 0 for a client that waits before streaming
            role.core.zenoh_telemetry.update()
            role.run_lockstep()
        else:
            role.run_realtime()
    finally:
        role.session.close()
        if role.truth_log is not None:
            role.truth_log.close()
        counters = dict(role.core.counters)
        counters["set point messages received"] = role.setpoints
        if role.stalled:
            counters["samples dropped by --stall-after"] = role.stalled
        if role.session.put_errors:
            counters["samples not sent (no router)"] = role.session.put_errors
        if counters:
            summary = ", ".join(f"{k}: {v}" for k, v in sorted(counters.items()))
            _err(f"sitl autopilot: counted {summary}")
    return 0
