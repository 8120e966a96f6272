"""The bridge loop: telemetry -> state -> reference -> Controller.step -> setpoint, with PX4's handshake.

A thin imperative shell around the pure ``Controller.step``. ``pump(messages)`` does everything per batch of
received messages: telemetry update, and a control cycle when one is due:

- lockstep (``motors`` by default; ``--lockstep`` against the SITL autopilot): on telemetry arrival, the peer's
  clock advancing one step per setpoint. For a simulator, one cycle per simulator step (HIL_SENSOR is the
  tick, as for PX4; HIL_STATE_QUATERNION gives the state), never two. Staleness is judged on the peer's clock.
- real time (``rates``/``torque-thrust`` by default, as against a real PX4): a timer at ``rate`` using the
  newest telemetry; staleness is judged on the wall clock.

Safety: a cycle whose telemetry is stale (older than ``max_age``), not finite or not unit, or whose controller
output is not finite, sends no new control: the last safe command is held for ``grace`` seconds, then the
stream stops (so the autopilot's own offboard-loss failsafe takes over) and ``TelemetryLost`` is raised. No
heartbeat from the peer for ``peer_timeout`` seconds (a simulator: no message at all; lockstep: no telemetry
although setpoints go out) raises ``PeerLost``; ``reconnect`` waits for the peer and flies again. The
autopilot leaving OFFBOARD or disarming mid-flight ends the flight with a clear message (a disarm by PX4's land
detector at touchdown is a normal end). Ctrl-C (SIGINT) switches to a landing reference from where the
vehicle is, lands, disarms, and ends with ``Interrupted`` (exit 130); a second Ctrl-C stops streaming at once.

Every failure raises ``BridgeError`` with one message and an exit code (``EXIT_*``).
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from tiltlink.link.mavlink.framing import RawMessage, mavlink
from tiltlink.link.mavlink.offboard import Offboard, OffboardError, is_armed, is_offboard
from tiltlink.link.mavlink.outputs import OutputEncoder, output_is_finite
from tiltlink.link.mavlink.telemetry import RAW_IDS, Telemetry
from tiltlink.link.mavlink.transport import HeartbeatTimeout, Link, LinkError, PeerLost
from tiltlink.log.recorder import NullRecorder

DEFAULT_CONNECT = {
    "motors": "tcp:127.0.0.1:4560",
    "torque-thrust": "udpin:127.0.0.1:14540",
    "rates": "udpin:127.0.0.1:14540",
}
#: received but not needed by the loop: counted only (decoded when recording)
SKIP_IDS = frozenset(
    (
        mavlink.MAVLINK_MSG_ID_ATTITUDE,
        mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
        mavlink.MAVLINK_MSG_ID_ALTITUDE,
        mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
        mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET,
        mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
    )
)
DEFAULT_RATE = {"motors": 1000.0, "torque-thrust": 250.0, "rates": 250.0}
#: [s] lockstep: non-blocking reads for the peer's next step this long before sleeping in select() (run_until)
LOCKSTEP_SPIN = 0.001

# Exit codes (one per failure class; 0 = flew and landed).
EXIT_OK = 0
EXIT_USAGE = 2
EXIT_NO_PEER = 3
EXIT_PEER_LOST = 4
EXIT_HANDSHAKE = 5
EXIT_TELEMETRY = 6
EXIT_INTERRUPTED = 130


class BridgeError(RuntimeError):
    """A failure that ends the flight: one clear message and the process exit code."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


class TelemetryLost(BridgeError):
    def __init__(self, message: str) -> None:
        super().__init__(message, EXIT_TELEMETRY)


class Interrupted(BridgeError):
    def __init__(self, message: str) -> None:
        super().__init__(message, EXIT_INTERRUPTED)


@dataclass(frozen=True)
class BridgeOptions:
    """What ``tiltlink run`` configures. Times in [s], rates in [Hz]."""

    output: str = "motors"  # motors | torque-thrust | rates
    connect: str | None = None  # None: DEFAULT_CONNECT[output]
    rate: float | None = None  # control rate; None: DEFAULT_RATE[output]
    lockstep: bool = True  # peer advances one step per setpoint (False: real time, timer-driven)
    law: str = "tilt"
    allocation: str = "prioritized"
    max_age: float = 0.05
    grace: float = 0.2
    peer_timeout: float = 1.5
    heartbeat_timeout: float = 10.0
    target_system: int = 1
    target_component: int = 0  # 0: any component of the target system
    reconnect: bool = False
    prestream: float = 0.5  # setpoints streamed before OFFBOARD / arming [s of flight clock]
    max_rate: float = 30.0  # rates-mode clamp [rad/s]
    land_speed: float = 0.5  # Ctrl-C landing descent [m/s]
    telemetry_rate: float | None = None  # requested telemetry rate; None: the control rate
    busy_poll: bool = False  # spin on non-blocking reads instead of sleeping in select (lower latency, 1 core)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def url(self) -> str:
        return self.connect or DEFAULT_CONNECT[self.output]

    @property
    def control_rate(self) -> float:
        return float(self.rate or DEFAULT_RATE[self.output])


def _num(x: float, digits: int) -> float | None:
    return round(x, digits) if math.isfinite(x) else None


def _pct(sorted_xs: list[float], p: float) -> float:
    if not sorted_xs:
        return math.nan
    i = min(len(sorted_xs) - 1, max(0, round(p / 100.0 * (len(sorted_xs) - 1))))
    return sorted_xs[i]


@dataclass
class FlightStats:
    """What happened, for the summary: counts, errors [deg, m], saturation, timing [s]."""

    cycles: int = 0
    control_cycles: int = 0
    held: int = 0
    tilt_limited: int = 0
    thrust_limited: int = 0
    yaw_limited: int = 0
    late: int = 0  # control cycles more than one period late (timer behind, or latency > period)
    skipped: int = 0  # attitude samples that got no cycle of their own (a newer one came in the same batch)
    max_red_deg: float = 0.0
    max_yaw_deg: float = 0.0
    final_pos_err: float = math.nan
    final_red_deg: float = math.nan
    final_yaw_deg: float = math.nan
    flight_time: float = 0.0  # [s] of the flight clock from arming to the end of the mission
    flight_wall_time: float = 0.0  # [s] of wall clock over the same span
    wall_time: float = 0.0  # [s] of wall clock of the whole run (connect, handshake, flight, disarm)
    compute: list[float] = field(default_factory=list)
    latency: list[float] = field(default_factory=list)  # [s] telemetry batch in -> send() returned
    to_send: list[float] = field(default_factory=list)  # [s] telemetry batch in -> send() called

    def summary(self) -> dict[str, Any]:
        c = sorted(self.compute)
        lat = sorted(self.latency)
        pre = sorted(self.to_send)
        n = max(1, self.control_cycles)
        return {
            "cycles": self.cycles,
            "control_cycles": self.control_cycles,
            "held_cycles": self.held,
            "flight_time_s": round(self.flight_time, 3),
            "wall_time_s": round(self.wall_time, 3),
            "flight_wall_time_s": round(self.flight_wall_time, 3),
            "realtime_factor": round(self.flight_time / self.flight_wall_time, 2)
            if self.flight_wall_time > 0
            else None,
            "max_reduced_err_deg": round(self.max_red_deg, 2),
            "max_yaw_err_deg": round(self.max_yaw_deg, 2),
            "final_pos_err_m": _num(self.final_pos_err, 4),
            "final_reduced_err_deg": _num(self.final_red_deg, 3),
            "final_yaw_err_deg": _num(self.final_yaw_deg, 3),
            "tilt_limited_fraction": round(self.tilt_limited / n, 4),
            "thrust_limited_fraction": round(self.thrust_limited / n, 4),
            "yaw_limited_fraction": round(self.yaw_limited / n, 4),
            "compute_us_p50": round(_pct(c, 50) * 1e6, 1) if c else None,
            "compute_us_p99": round(_pct(c, 99) * 1e6, 1) if c else None,
            "latency_us_p50": round(_pct(lat, 50) * 1e6, 1) if lat else None,
            "latency_us_p99": round(_pct(lat, 99) * 1e6, 1) if lat else None,
            "to_send_us_p50": round(_pct(pre, 50) * 1e6, 1) if pre else None,
            "to_send_us_p99": round(_pct(pre, 99) * 1e6, 1) if pre else None,
            "late_fraction": round(self.late / max(1, self.control_cycles), 5),
            "skipped_telemetry": self.skipped,
        }


class LandingReference:
    """Ctrl-C landing: hold x, y and yaw where the vehicle is, descend at ``speed`` [m/s] to ``ground``."""

    def __init__(
        self, make_reference: Callable[..., Any], p: tuple, yaw: float, t0: float, speed: float, ground: float
    ):
        self.make = make_reference
        self.p, self.yaw, self.t0, self.speed, self.ground = p, yaw, t0, speed, ground

    def reference(self, t: float) -> Any:
        z = max(self.ground - 0.1, self.p[2] - self.speed * (t - self.t0))
        vz = -self.speed if z > self.ground - 0.1 else 0.0
        return self.make((self.p[0], self.p[1], z), (0.0, 0.0, vz), (0.0, 0.0, 0.0), self.yaw, 0.0)


class Bridge:
    """One flight: connect, handshake, fly ``mission``, land, disarm. ``run()`` returns the stats.

    ``controller``: an object with ``step(state, ref) -> ControlOutput`` (tiltlink.control.controller.Controller).
    ``mission``: ``reference(t)``, ``phase(t)``, ``duration`` (tiltlink.control.reference.Mission), t from arming.
    ``state_type``/``reference_type``: the core's VehicleState and Reference (passed in, so this shell does
    not fix the core's import paths).
    """

    def __init__(
        self,
        opts: BridgeOptions,
        config: Any,
        controller: Any,
        mission: Any,
        state_type: Callable[..., Any],
        reference_type: Callable[..., Any],
        recorder: Any = None,
        say: Callable[[str], None] | None = None,
    ) -> None:
        self.opts = opts
        self.config = config
        self.controller = controller
        self.mission = mission
        self.State = state_type
        self.Reference = reference_type
        self.rec = recorder if recorder is not None else NullRecorder()
        self._say = say or (lambda s: print(f"tiltlink: {s}", file=sys.stderr, flush=True))
        self.motors = opts.output == "motors"
        self.lockstep = opts.lockstep
        self.event_driven = self.motors or opts.lockstep
        self.period = 1.0 / opts.control_rate
        self._prev_cycle: tuple[int | None, float] = (None, 0.0)  # (flight clock [ns], wall send time [s])
        self.link = self._new_link()
        self.tel = Telemetry(max_age=opts.max_age)
        self.enc = OutputEncoder(
            opts.output,
            config.geometry,
            opts.target_system,
            opts.target_component or 1,
            max_rate=opts.max_rate,
            lockstep=opts.lockstep,
        )
        self.stats = FlightStats()
        self.stage = "prestream"  # prestream -> flying -> landed -> done
        self.armed_local = False  # motors: we are the autopilot
        self.streamed = 0
        self.last_cmds: tuple[float, ...] = self.enc.idle()
        self.bad_since: float | None = None
        self.bad_reason = ""
        self.t_arm: float | None = None
        self.origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.landing: LandingReference | None = None
        self.interrupts = 0
        self.reconnects = 0
        self._tick_late = False
        self._last_cycle_clock = -math.inf
        self._texts_seen = 0
        self._raw_queue: list[tuple[str, int, Any]] = []
        self.auto_disarmed = False
        self.next_tick = 0.0
        self.next_hello = 0.0
        self.t_wall0 = time.monotonic()
        self.last_trigger_wall = 0.0
        self.last_telemetry_wall = 0.0
        self._time_usec = 0

    def _new_link(self) -> Link:
        o = self.opts
        link = Link(
            o.url,
            o.target_system,
            o.target_component,
            raw_ids=RAW_IDS,
            skip_ids=SKIP_IDS,
            any_message_is_alive=o.output == "motors",
        )
        if not isinstance(self.rec, NullRecorder):
            link.on_raw = self._record_raw
        return link

    # -- reporting ---------------------------------------------------------------------------------------
    def say(self, text: str, level: str = "INFO") -> None:
        self._say(text)
        self.rec.event(self._t_ns(), level, text)

    def _t_ns(self) -> int:
        t = self.tel.t_now if self.tel.have_attitude else 0.0
        return max(0, int(t * 1e9))

    def _record_raw(self, direction: str, msg: Any) -> None:
        """Queue a MAVLink message for the log; written by ``_flush_raw`` after the setpoint is out."""
        self._raw_queue.append((direction, self._t_ns(), msg))

    def _flush_raw(self) -> None:
        q = self._raw_queue
        if not q:
            return
        log = self.rec.log_mavlink
        for direction, t_ns, m in q:
            if type(m) is RawMessage:
                m = m.decoded()
            log(direction, t_ns, m.get_msgbuf(), m)
        q.clear()

    # -- the per-batch pump ------------------------------------------------------------------------------
    def pump(self, msgs: list[Any]) -> None:
        """Take received messages; run a control cycle when due; watch the peer."""
        now = time.monotonic()
        trig = False
        tel = self.tel
        for m in msgs:
            if tel.update(m, now):
                if trig:
                    self.stats.skipped += 1  # an older attitude sample superseded within this batch
                trig = True
        if self.motors:
            # one cycle per simulator step: HIL_SENSOR is PX4's lockstep tick, and HIL_STATE_QUATERNION of the same
            # step arriving in a later read must not trigger a second setpoint (the simulator would step twice)
            trig = tel.t_clock > self._last_cycle_clock
        if self.event_driven:
            if trig:
                self.last_trigger_wall = self.last_telemetry_wall = now
                self.cycle(now, now)
            else:
                self._kick()
        elif now >= self.next_tick:
            if self.next_tick and now - self.next_tick > self.period:
                self._tick_late = True  # more than one period behind the schedule: resynchronize
                self.next_tick = now + self.period
            else:
                self.next_tick = (self.next_tick or now) + self.period
            self.cycle(now, now)
            self._tick_late = False
        if self.stage == "flying" and not self.motors and not self.auto_disarmed:
            hb = self.link.heartbeat
            landing = self.landing is not None or self.mission.phase(tel.t_now - (self.t_arm or 0.0)) in (
                "land",
                "done",
            )
            if landing and not is_armed(hb):
                self.auto_disarmed = True  # PX4's land detector disarmed it (COM_DISARM_LAND): a normal end
                self.say("the autopilot disarmed after touchdown")
            elif not (is_armed(hb) and is_offboard(hb)):
                what = "disarmed" if not is_armed(hb) else f"left OFFBOARD (custom_mode 0x{hb.custom_mode:08x})"
                raise BridgeError(
                    f"the autopilot {what} during the flight (failsafe, RC or ground station?); the bridge stopped "
                    "streaming and leaves the vehicle to the autopilot",
                    EXIT_HANDSHAKE,
                )
        if now >= self.next_hello:
            self.next_hello = now + 1.0
            self.link.send_heartbeat()
        if len(self.link.statustexts) > self._texts_seen:
            for sev, text in self.link.statustexts[self._texts_seen :]:
                self.say(f"autopilot: {text}", "WARN" if sev <= mavlink.MAV_SEVERITY_WARNING else "INFO")
            self._texts_seen = len(self.link.statustexts)
        if self._raw_queue:
            self._flush_raw()
        if self.link.heartbeat_age(now) > self.opts.peer_timeout and self.link.last_heartbeat:
            raise PeerLost(
                f"no {'message' if self.motors else 'heartbeat'} from system {self.opts.target_system} on "
                f"{self.link.url} for "
                f"{self.link.heartbeat_age(now):.1f} s (limit {self.opts.peer_timeout:g} s)"
            )

    def _armed(self) -> bool:
        return self.armed_local if self.motors else is_armed(self.link.heartbeat)

    def reference(self, t: float) -> tuple[Any, str]:
        """Reference at flight time t (since arming), shifted to where the vehicle was at arming."""
        if self.landing is not None:
            return self.landing.reference(t), "land"
        ref = self.mission.reference(t)
        ox, oy, oz = self.origin
        if ox or oy or oz:
            p = ref.p
            ref = ref._replace(p=(p[0] + ox, p[1] + oy, p[2] + oz))
        return ref, self.mission.phase(t)

    def cycle(self, now: float, t_in: float) -> None:
        """One control cycle: compute (or hold) and send one setpoint."""
        tel = self.tel
        enc = self.enc
        stats = self.stats
        stats.cycles += 1
        t_flight = tel.t_now
        self._last_cycle_clock = tel.t_clock
        self._time_usec = int(t_flight * 1e6) if math.isfinite(t_flight) else 0
        armed = self._armed()
        flying = self.stage == "flying" and armed
        out = None
        if not flying:
            cmds = enc.idle()
            prob = None
        else:
            clock = max(tel.t_att, tel.t_pos, tel.t_clock) if self.lockstep else now
            prob = tel.problem(clock, lockstep=self.lockstep)
            if prob is None:
                t0 = time.perf_counter()
                t_rel = t_flight - (self.t_arm or 0.0)
                ref, phase = self.reference(t_rel)
                state = self.State(t_rel, tel.p, tel.v, tel.q, tel.w)
                out = self.controller.step(state, ref)
                if output_is_finite(out):
                    cmds = enc.commands(out)
                else:
                    prob = "controller output not finite"
                    out = None
                stats.compute.append(time.perf_counter() - t0)
            if prob is not None:
                ref_clock = t_flight if self.lockstep else now
                if self.bad_since is None:
                    self.bad_since = ref_clock
                    self.bad_reason = prob
                    self.say(f"no new control: {prob}; holding the last safe command", "WARN")
                if ref_clock - self.bad_since > self.opts.grace or not math.isfinite(ref_clock - self.bad_since):
                    raise TelemetryLost(
                        f"stopped streaming setpoints: {self.bad_reason} for more than {self.opts.grace:g} s; "
                        "the autopilot's own offboard-loss failsafe takes over"
                    )
                cmds = self.last_cmds
                stats.held += 1
            else:
                if self.bad_since is not None:
                    self.say("telemetry valid again; control resumed")
                self.bad_since = None
                self.last_cmds = cmds
        frame = enc.wire(cmds, self._time_usec, armed if self.motors else True)
        t_send = time.monotonic()
        self.link.send_frame(enc.packer, frame)
        self.streamed += 1
        if out is not None:
            stats.to_send.append(t_send - t_in)
            lat = time.monotonic() - t_in
            stats.latency.append(lat)
            late = self._tick_late or lat > self.period
            stats.late += late
            self._account(out, ref, state, phase, cmds, late, t_send)
        if self._raw_queue:
            self._flush_raw()

    def _account(
        self, out: Any, ref: Any, state: Any, phase: str, cmds: tuple[float, ...], late: bool, t_send: float
    ) -> None:
        stats = self.stats
        stats.control_cycles += 1
        stats.tilt_limited += out.tilt_limited
        stats.thrust_limited += out.thrust_limited
        stats.yaw_limited += out.yaw_limited
        red, yaw = math.degrees(out.red_err), math.degrees(out.yaw_err)
        if phase == "scenario":
            stats.max_red_deg = max(stats.max_red_deg, red)
            stats.max_yaw_deg = max(stats.max_yaw_deg, abs(yaw))
            e = (ref.p[0] - state.p[0], ref.p[1] - state.p[1], ref.p[2] - state.p[2])
            stats.final_pos_err = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            stats.final_red_deg, stats.final_yaw_deg = red, yaw
        rec = self.rec
        if isinstance(rec, NullRecorder):
            return
        t_ns = self._t_ns()  # the flight clock: the peer's (simulated, in lockstep) time
        # measured period since the previous control cycle: flight clock in lockstep, wall clock in real time
        prev_ns, prev_send = self._prev_cycle
        if prev_ns is None:
            period = self.period
        else:
            period = (t_ns - prev_ns) * 1e-9 if self.lockstep else t_send - prev_send
        self._prev_cycle = (t_ns, t_send)
        timing = {
            "period_s": period,
            "compute_s": self.stats.compute[-1],
            "telemetry_age_s": max(0.0, time.monotonic() - self.tel.arr_att),
            "late": bool(late),
        }
        rec.cycle(t_ns, state, ref, out, phase, cmds, timing)

    # -- the flight --------------------------------------------------------------------------------------
    def run_until(self, done: Callable[[], bool], timeout: float | None = None) -> bool:
        """Poll and pump until ``done()``; False when ``timeout`` [s] passed first.

        Lockstep: up to ``LOCKSTEP_SPIN`` of non-blocking reads before sleeping in select(), because the peer's
        next step comes within tens of microseconds of our setpoint, and being woken from select() costs more
        than that here (it was most of the lockstep cycle). Real time sleeps in select() unless ``busy_poll``.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        busy, timer = self.opts.busy_poll, not self.event_driven
        spin = LOCKSTEP_SPIN if self.lockstep and self.event_driven and not busy else 0.0
        link, pump = self.link, self.pump
        clock = time.perf_counter
        while not done():
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return False
            if busy:
                wait = 0.0
            elif timer:  # sleep until the next tick, waking for telemetry meanwhile
                wait = min(0.002, max(0.0, self.next_tick - now))
            else:
                wait = 0.002
            if spin:
                poll = link.poll
                end = clock() + spin
                msgs = poll(0.0)
                while not msgs and clock() < end:
                    msgs = poll(0.0)
                pump(msgs or poll(wait))
            else:
                pump(link.poll(wait))
        return True

    def _kick(self) -> None:
        """Lockstep: the peer's clock waits for our setpoints. Before the first attitude message, send idle
        setpoints every 2 ms (wall) to start it; later, resend the last setpoint after 50 ms without telemetry."""
        now = time.monotonic()
        if self.stage not in ("prestream", "flying"):
            return
        if not self.tel.have_attitude:
            if now - self.last_trigger_wall > 0.002:
                self.last_trigger_wall = now
                self.link.send(self.enc.message(self.enc.idle(), 0, armed=False))
        elif now - self.last_trigger_wall > 0.05:
            if self.last_telemetry_wall and now - self.last_telemetry_wall > self.opts.peer_timeout:
                raise PeerLost(
                    f"{self.link.url}: no telemetry for {now - self.last_telemetry_wall:.1f} s although setpoints "
                    "keep going out (limit {:g} s)".format(self.opts.peer_timeout)
                )
            self.last_trigger_wall = now
            self.cycle(now, now)

    def _connect(self) -> None:
        # after a loss with --reconnect: wait until the peer is back (or Ctrl-C)
        timeout = self.opts.heartbeat_timeout if not self.reconnects else 365 * 86400.0
        self.link.open(timeout=timeout)
        hb = self.link.wait_heartbeat(timeout, on_message=lambda m: self.tel.update(m, time.monotonic()))
        self.say(f"{hb.get_type()} from system {hb.get_srcSystem()}/{hb.get_srcComponent()} on {self.link.url}")
        self.link.last_heartbeat = self.last_telemetry_wall = time.monotonic()

    def _request_streams(self) -> None:
        rate = self.opts.telemetry_rate or self.opts.control_rate
        if self.motors:
            ids = [mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION]
        else:
            ids = [mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED]
        for msg_id in ids:
            name = mavlink.mavlink_map[msg_id].msgname
            if self.motors:  # PX4 itself asks its simulator this way and expects no answer
                self.link.send(
                    mavlink.MAVLink_command_long_message(
                        self.opts.target_system,
                        self.opts.target_component or 1,
                        mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                        0,
                        msg_id,
                        1e6 / rate,
                        0,
                        0,
                        0,
                        0,
                        0,
                    )
                )
                continue
            try:
                result = self.link.request_interval(msg_id, rate, tick=self.pump)
            except LinkError:
                self.say(f"SET_MESSAGE_INTERVAL {name} at {rate:g} Hz: no answer", "WARN")
                continue
            if result != mavlink.MAV_RESULT_ACCEPTED:
                self.say(f"SET_MESSAGE_INTERVAL {name} at {rate:g} Hz refused (result {result})", "WARN")

    def _wait_telemetry(self, timeout: float) -> None:
        def ok() -> bool:
            return self.tel.have_attitude and self.tel.have_position

        if not self.run_until(ok, timeout):
            rates = self.link.meter.rates()
            raise BridgeError(
                f"no attitude and position telemetry from {self.link.url} within {timeout:g} s "
                f"(received: {rates or 'nothing'}). The bridge needs ATTITUDE_QUATERNION + LOCAL_POSITION_NED "
                "(or ODOMETRY) from an autopilot, HIL_STATE_QUATERNION from a simulator.",
                EXIT_NO_PEER,
            )

    def _start_flying(self) -> None:
        tel = self.tel
        self.t_arm = tel.t_now
        self.origin = (tel.p[0], tel.p[1], tel.p[2])
        self.stage = "flying"
        self.say(f"armed; flying {self.mission_name()} from ({tel.p[0]:.2f}, {tel.p[1]:.2f}, {tel.p[2]:.2f}) m")

    def mission_name(self) -> str:
        sc = getattr(self.mission, "scenario", None)
        return getattr(sc, "name", "the mission")

    def _flight_done(self) -> bool:
        if self.stage != "flying" or self.auto_disarmed:
            return True
        t = self.tel.t_now - (self.t_arm or 0.0)
        if self.landing is not None:
            z_ground = self.landing.ground
            return self.tel.p[2] < z_ground + 0.05 and abs(self.tel.v[2]) < 0.2 and t - self.landing.t0 > 0.5
        return self.mission.phase(t) == "done"

    def _on_sigint(self, signum: int, frame: object) -> None:
        self.interrupts += 1
        if self.interrupts >= 2 or self.stage != "flying":
            raise KeyboardInterrupt
        tel = self.tel
        t = tel.t_now - (self.t_arm or 0.0)
        yaw = 2.0 * math.atan2(tel.q[3], tel.q[0])
        self.landing = LandingReference(self.Reference, tel.p, yaw, t, self.opts.land_speed, self.origin[2])
        name = "SIGTERM" if signum == signal.SIGTERM else "Ctrl-C"
        self._say(f"{name}: landing where we are, then disarming (again to stop streaming at once)")

    def run(self) -> FlightStats:
        """Fly the whole mission. Raises BridgeError (with .code) on every failure path."""
        prev: dict[int, Any] = {}
        for sig in (signal.SIGINT, signal.SIGTERM):  # SIGTERM (a supervisor stopping us) lands too
            try:
                prev[sig] = signal.signal(sig, self._on_sigint)
            except ValueError:  # not in the main thread
                break
        self.t_wall0 = time.monotonic()
        try:
            self._fly()
        except HeartbeatTimeout as exc:
            raise BridgeError(str(exc), EXIT_NO_PEER) from None
        except PeerLost as exc:
            raise BridgeError(f"peer lost: {exc}; stopped", EXIT_PEER_LOST) from None
        except OffboardError as exc:
            raise BridgeError(f"handshake failed ({exc.result}): {exc}", EXIT_HANDSHAKE) from None
        except LinkError as exc:
            raise BridgeError(str(exc), EXIT_NO_PEER) from None
        except KeyboardInterrupt:
            raise Interrupted(
                "interrupted: stopped streaming setpoints at once (the autopilot's failsafe takes over)"
            ) from None
        finally:
            self._flush_raw()
            self.stats.wall_time = time.monotonic() - self.t_wall0
            for sig, handler in prev.items():
                signal.signal(sig, handler)
            self.link.close()
        if self.landing is not None:
            raise Interrupted("interrupted (Ctrl-C or SIGTERM): landed and disarmed")
        return self.stats

    def _fly(self) -> None:
        while True:
            try:
                self._connect()
                self._request_streams()
                self._wait_telemetry(self.opts.heartbeat_timeout)
                self._handshake_and_fly()
                return
            except (PeerLost, TelemetryLost) as exc:
                if not self.opts.reconnect:
                    raise
                self.say(f"{exc}; waiting to reconnect", "WARN")
                self.reconnects += 1
                self.link.close()
                self.link = self._new_link()
                self._texts_seen = 0
                self.tel = Telemetry(max_age=self.opts.max_age)
                self.stage, self.armed_local, self.t_arm = "prestream", False, None
                self.bad_since = None
                self.last_trigger_wall = self.last_telemetry_wall = 0.0
                self._last_cycle_clock = -math.inf

    def _handshake_and_fly(self) -> None:
        n_pre = max(3, int(self.opts.prestream * self.opts.control_rate))
        off = Offboard(self.link, self.pump, lambda: self.streamed, say=self.say)
        off.prestream(n_pre, timeout=max(10.0, 4 * self.opts.prestream))
        self.say(self.rates_report())
        if self.motors:
            self.armed_local = True
        else:
            if not is_armed(self.link.heartbeat):
                off.start_offboard()
                off.arm()
        self._start_flying()
        t_wall_arm, t_arm = time.monotonic(), self.tel.t_now
        self.run_until(self._flight_done)
        self.stats.flight_wall_time += time.monotonic() - t_wall_arm
        self.stats.flight_time += self.tel.t_now - t_arm
        self.stage = "landed"
        if self.motors:
            self.armed_local = False
            start = self.streamed
            self.run_until(lambda: self.streamed - start >= 5, timeout=2.0)
            self.say("landed; motors stopped (disarmed)")
        else:
            if not self.auto_disarmed:
                off.disarm()
            self.say("landed and disarmed")
        self.stage = "done"
        self.say(f"{self.rates_report()}; ignored {self.link.ignored} messages from other systems")

    def rates_report(self) -> str:
        """What arrives, against what was asked for: wall-clock Hz, and per second of the peer's clock."""
        want = self.opts.telemetry_rate or self.opts.control_rate
        used = ("HIL_STATE_QUATERNION",) if self.motors else ("ATTITUDE_QUATERNION", "LOCAL_POSITION_NED")
        wall = self.link.meter.rates(min_count=2)
        got = ", ".join(f"{n} {wall.get(n, 0.0):g} Hz" for n in used)
        fr = self.tel.flight_rates()
        return (
            f"telemetry (requested {want:g} Hz): {got} wall clock; attitude {fr['attitude']:g} Hz, "
            f"position {fr['position']:g} Hz of the peer's clock"
        )


__all__ = [
    "DEFAULT_CONNECT",
    "DEFAULT_RATE",
    "Bridge",
    "BridgeError",
    "BridgeOptions",
    "FlightStats",
    "Interrupted",
    "TelemetryLost",
]
