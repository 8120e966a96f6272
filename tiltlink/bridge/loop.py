"""The bridge loop: telemetry -> state -> reference -> Controller.step -> set point, over a ``VehicleLink``
(``tiltlink.link.vehicle``). ``pump(n)`` runs after every poll of the link: a control cycle when due, then the
vehicle watch:

- event-driven (``motors`` by default; ``--lockstep`` against the SITL autopilot): a cycle on each new telemetry
  step, the peer's clock advancing one step per set point. For a simulator one cycle per simulator step (the
  link's ``t_clock``, PX4's HIL_SENSOR tick), never two. Staleness is judged on the peer's clock.
- real time (``rates``/``torque-thrust`` by default, as against a real PX4): ``TimerTicks`` at ``rate`` using the
  newest telemetry; staleness is judged on the wall clock by each sample's arrival time. The loop sleeps until
  the next deadline and the link then takes what arrived, each sample with its arrival time (``take_until``); a
  late cycle is one cycle, the deadlines it missed are skipped and counted (``stats.skipped_deadlines``).

Safety (``SafetyGate``): a cycle whose telemetry is stale, not finite or not unit, or whose controller output is
not finite, sends no new control: the hold (the last safe command; in ``rates``, a level attitude) is sent for
``grace`` seconds, then the stream stops (so the autopilot's own offboard-loss failsafe takes over) and
``TelemetryLost`` is raised. No proof of life for
``peer_timeout`` (lockstep: no telemetry although set points go out) raises ``PeerLost``. The autopilot leaving
OFFBOARD or disarming mid-flight ends the flight with a clear message (a disarm by PX4's land detector at
touchdown is a normal end). Every failure raises ``BridgeError`` with one message and an exit code (``EXIT_*``);
reconnecting and the landing on an interrupt are the flight's (``tiltlink.bridge.flight``).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

from tiltlink.bridge.options import (
    EXIT_HANDSHAKE,
    BridgeError,
    BridgeOptions,
    TelemetryLost,
)
from tiltlink.bridge.recording import FlightLog
from tiltlink.bridge.safety import SafetyGate
from tiltlink.bridge.scheduler import TimerTicks
from tiltlink.bridge.stages import CONTROLLED, Event, Stage, advance, simulator_armed
from tiltlink.bridge.stats import FlightStats
from tiltlink.control.controller import Controller, ControlOutput, PositionIntegral, VehicleState, output_is_finite
from tiltlink.control.mission import Landing, Mission
from tiltlink.control.prediction import predict_translation, thrust_acceleration
from tiltlink.control.reentry import Reentry
from tiltlink.control.reference import Reference
from tiltlink.link.errors import PeerLost
from tiltlink.link.state import TelemetryState
from tiltlink.link.vehicle import Commands, VehicleLink
from tiltlink.log import FlightRecorder, NullRecorder
from tiltlink.wire.frames import Quat

#: the stages the per-cycle code compares with, looked up once (a 3.11 Enum member lookup costs ~0.4 us)
_FLYING, _LOST, _RESUME, _WATCHED = Stage.FLYING, Stage.LOST, Stage.RESUME, frozenset((Stage.PRESTREAM, Stage.FLYING))

#: [s] lockstep: non-blocking reads for the peer's next step this long before sleeping in select() (run_until)
LOCKSTEP_SPIN = 0.001


class ControlLoop:
    """The per-cycle machinery of a flight: poll the link, run a control cycle when due, watch the vehicle.

    ``connect()`` makes a new, unopened ``VehicleLink`` (called again after a peer loss with ``reconnect``);
    ``controller``: the pure ``Controller``; ``mission``: the references from arming (t = 0) to landing. The
    flight sequence around it (connect, handshake, land, disarm) is ``tiltlink.bridge.flight.Bridge``, which
    moves ``stage`` on by `advance` (`tiltlink.bridge.stages`) and sets what the reference is built from:
    ``t_arm`` and ``origin`` (at arming), ``landing`` (after an interrupt) and ``reentry`` (after a resume).
    """

    def __init__(
        self,
        opts: BridgeOptions,
        connect: Callable[[], VehicleLink],
        controller: Controller,
        mission: Mission,
        recorder: FlightRecorder | None = None,
        say: Callable[[str], None] | None = None,
    ) -> None:
        self.opts = opts
        self.connect = connect
        self.controller = controller
        self.mission = mission
        self.rec: FlightRecorder = recorder if recorder is not None else NullRecorder()
        self._say = say or (lambda s: print(f"tiltlink: {s}", file=sys.stderr, flush=True))
        self.lockstep = opts.lockstep
        self.period = 1.0 / opts.control_rate
        self.log = FlightLog(self.rec, self.flight_ns, opts.lockstep, self.period)
        self.link = self._new_link()
        self.simulator = self.link.simulator  # we are the autopilot: arm locally, one set point per step
        self.event_driven = self.simulator or opts.lockstep
        self.steps_by_clock = self.simulator or (opts.lockstep and self.link.lockstep_clock)
        self.ticks = TimerTicks(self.period)
        self.gate = SafetyGate(opts.grace, self.link.encoder.idle(), self._hold)
        self.stats = FlightStats()
        self.stage = Stage.PRESTREAM
        self.streamed = 0
        self.t_arm: float | None = None
        self.origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.landing: Landing | None = None
        self.reentry: Reentry | None = None  # the way back onto the mission after a loss (--reconnect)
        self.integral: PositionIntegral | None = None  # the position loop's integrator, carried cycle to cycle
        self.thrust: float | None = None  # [N] the last applied collective thrust (None: idle or none yet)
        self._last_cycle_clock, self._n_att_seen, self._time_usec = -math.inf, 0, 0
        self.next_hello, self.t_wall0 = 0.0, time.monotonic()
        self.last_trigger_wall = self.last_telemetry_wall = 0.0

    @property
    def tel(self) -> TelemetryState:
        return self.link.telemetry

    def _new_link(self) -> VehicleLink:
        link = self.connect()
        if self.rec.enabled:
            link.record_wire()
        return link

    # -- what the flight sequence changes ----------------------------------------------------------------
    def advance(self, event: Event) -> Stage:
        """Move ``stage`` on by ``event`` (`tiltlink.bridge.stages.advance`: IllegalTransition if it cannot
        happen now); returns the new stage."""
        self.stage = advance(self.stage, event)
        return self.stage

    def _hold(self, last: Commands, q: Quat) -> Commands:
        """The safety gate's hold (``SetpointEncoder.hold``: a level attitude in rates output)."""
        return self.link.encoder.hold(last, q, self.controller.config.hover_thrust)

    def opened(self) -> None:
        """The link is open: the peer counts as alive from now, and its telemetry so far triggers no cycle."""
        now = time.monotonic()
        self.link.mark_alive(now)
        self.last_telemetry_wall = now
        self._n_att_seen = self.tel.n_att

    def restart(self) -> None:
        """Start over with a new, unopened link (``RESTART``: lost before flying, or a simulator lost)."""
        self.advance(Event.RESTART)
        self.link.close()
        self.link = self._new_link()
        self.gate.reset(self.link.encoder.idle())
        self.t_arm = None
        self.thrust = None
        self.last_trigger_wall = self.last_telemetry_wall = 0.0
        self._last_cycle_clock = -math.inf

    def next_step_triggers(self) -> None:
        """The peer's next step triggers a cycle even if its clock went back (after a loss)."""
        self._last_cycle_clock = -math.inf

    def announce(self, text: str) -> None:
        """Say ``text`` without recording it (from a signal handler, which may run during a recorder write)."""
        self._say(text)

    # -- reporting ---------------------------------------------------------------------------------------
    def say(self, text: str, level: str = "INFO") -> None:
        self._say(text)
        self.rec.event(self.t_ns(), level, text)

    def clock(self) -> float:
        """The flight clock [s]. Lockstep: the peer's clock (the simulation's time; 0 before its first sample).
        Real time: this process's monotonic clock since the start, so a telemetry timestamp is data, never the
        clock (a far-future timestamp cannot end the mission, a stale flood cannot hold it)."""
        if self.lockstep:
            tel = self.tel
            return tel.t_now if tel.have_attitude else 0.0
        return time.monotonic() - self.t_wall0

    def t_ns(self) -> int:
        """The log time now [ns]: Unix time in real time, the flight clock in lockstep (``FlightLog``)."""
        return self.log.log_ns()

    def flight_ns(self) -> int:
        """The flight clock now [ns] (``clock``)."""
        return max(0, int(self.clock() * 1e9))

    # -- the per-poll pump -------------------------------------------------------------------------------
    def tick(self, timeout: float) -> None:
        """Poll the link for up to ``timeout`` [s] and pump: what a link calls while it waits for the vehicle."""
        self.pump(self.link.poll(timeout))

    def pump(self, received: int) -> None:
        """After a poll that accepted ``received`` messages: run a control cycle when due; watch the peer."""
        now = time.monotonic()
        link = self.link
        tel = link.telemetry
        n_att = tel.n_att
        trig = n_att > self._n_att_seen
        if trig:
            if n_att - self._n_att_seen > 1:
                self.stats.skipped += n_att - self._n_att_seen - 1  # older attitude samples superseded in this batch
            self._n_att_seen = n_att
        if self.steps_by_clock:
            # one cycle per simulator step: the newest step time of any sample is the tick (MAVLink HIL: HIL_SENSOR,
            # as for PX4; Zenoh: vehicle_odometry or vehicle_attitude), and a second message of the same step
            # arriving in a later read must not trigger a second set point (the simulator would step twice)
            trig = tel.t_clock > self._last_cycle_clock
        if self.event_driven:
            if trig:
                self.last_trigger_wall = self.last_telemetry_wall = now
                self.cycle(now, now)
            else:
                self._kick()
        elif self.ticks.due(now):  # one cycle however late: the deadlines missed are skipped and counted
            self.stats.skipped_deadlines = self.ticks.skipped
            self.cycle(now, now)
        for level, text in link.status_texts():  # first: what the autopilot said explains what follows
            self.say(f"autopilot: {text}", level)
        if self.stage is _FLYING and not self.simulator:
            armed = link.armed
            if not (armed and link.offboard):
                self._not_flying_offboard(armed)
        if now >= self.next_hello:
            self.next_hello = now + 1.0
            link.keepalive()
        if self.rec.enabled:
            self.log.frames(link)
        if self.stage is not _LOST:  # lost: waiting for the vehicle, for as long as it takes
            link.check_alive(now, self.opts.peer_timeout)

    def _not_flying_offboard(self, armed: bool) -> None:
        """The autopilot disarmed or left OFFBOARD while flying: after touchdown a disarm is PX4's land detector
        (COM_DISARM_LAND), a normal end; anything else ends the flight."""
        t = self.clock() - (self.t_arm or 0.0)
        if not armed and (self.landing is not None or self.mission.phase(t) in ("land", "done")):
            self.advance(Event.AUTOPILOT_DISARMED)
            self.say("the autopilot disarmed after touchdown")
            return
        what = "disarmed" if not armed else f"left OFFBOARD ({self.link.mode})"
        raise BridgeError(f"the autopilot {what} during the flight (failsafe, RC or ground station?); the bridge "
                          "stopped streaming and leaves the vehicle to the autopilot", EXIT_HANDSHAKE)  # fmt: skip

    def reference(self, t: float) -> tuple[Reference, str]:
        """Reference at flight time t (since arming), shifted to where the vehicle was at arming; while resuming,
        where the vehicle is; after a resume, blended from there into the mission (``Reentry``)."""
        if self.stage is _RESUME:
            tel = self.tel
            return Reference(tel.p, yaw=2.0 * math.atan2(tel.q[3], tel.q[0])), "resume"
        if self.landing is not None:
            ref, phase = self.landing.reference(t), "land"
        else:
            mission = self.mission
            ref, phase = mission.reference(t), mission.phase(t)
            ox, oy, oz = self.origin
            if ox or oy or oz:  # ``mission_reference``, written out (every cycle)
                p = ref.p
                ref = Reference((p[0] + ox, p[1] + oy, p[2] + oz), *ref[1:])
        if self.reentry is not None:
            if self.reentry.done(t):
                self.reentry = None
            else:
                return self.reentry.blend(t, ref), "reentry"
        return ref, phase

    def mission_reference(self, t: float) -> Reference:
        """The mission's reference at flight time t, shifted to where the vehicle was at arming."""
        ref = self.mission.reference(t)
        ox, oy, oz = self.origin
        if ox or oy or oz:
            p = ref.p
            ref = Reference((p[0] + ox, p[1] + oy, p[2] + oz), *ref[1:])  # ref with p shifted (no _replace)
        return ref

    def cycle(self, now: float, t_in: float) -> None:
        """One control cycle: compute (or hold) and send one set point."""
        if self.stage is _LOST:
            return  # no telemetry to compute from, and the autopilot's failsafe has the vehicle: send nothing
        link = self.link
        tel = link.telemetry
        stats = self.stats
        stats.cycles += 1
        t_flight = self.clock()
        self._last_cycle_clock = tel.t_clock
        self._time_usec = int(t_flight * 1e6) if math.isfinite(t_flight) else 0
        armed = simulator_armed(self.stage) if self.simulator else link.armed
        out: ControlOutput | None = None
        if not (self.stage in CONTROLLED and armed):
            cmds = link.encoder.idle()
            self.thrust = None
        else:
            clock = max(tel.t_att, tel.t_pos, tel.t_clock) if self.lockstep else now
            prob = tel.problem(clock, lockstep=self.lockstep)
            cmds_new: Commands | None = None
            if prob is None:
                t0 = time.perf_counter()
                t_rel = t_flight - (self.t_arm or 0.0)
                ref, phase = self.reference(t_rel)
                p, v = self.position_now()
                state = VehicleState(t_rel, p, v, tel.q, tel.w)
                out = self.controller.step(state, ref, self.integral)
                if output_is_finite(out):
                    self.integral = out.integral
                    self.thrust = out.f
                    cmds_new = link.encoder.commands(out)
                else:
                    prob = "controller output not finite"
                    out = None
                stats.last_compute = dt = time.perf_counter() - t0
                stats.compute.add(dt)
            gate = self.gate
            sent = gate.judge(t_flight if self.lockstep else now, cmds_new, prob, tel.q)
            if gate.note is not None:
                self.say(gate.note, "INFO" if prob is None and sent is not None else "WARN")
            if sent is None:
                raise TelemetryLost(gate.stop_message)
            stats.held += gate.held
            cmds = sent
        t_send = time.monotonic()
        link.send_setpoint(cmds, self._time_usec, armed if self.simulator else True)
        self.streamed += 1
        if out is not None:
            stats.to_send.add(t_send - t_in)
            lat = time.monotonic() - t_in
            stats.latency.add(lat)
            late = (self.ticks.late and not self.event_driven) or lat > self.period
            stats.late += late
            p, rp = state.p, ref.p
            stats.account(out, (rp[0] - p[0], rp[1] - p[1], rp[2] - p[2]), phase == "scenario")
            if self.rec.enabled:
                measured = None if state.p is tel.p else (tel.p, tel.v)  # brought forward: the sample as well
                self.log.cycle(state, ref, out, phase, cmds, late, t_send, stats.last_compute, tel.arr_att, measured)
        if self.rec.enabled:
            self.log.frames(link)

    def position_now(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Position and velocity at the attitude sample's time: the newest position sample brought forward over
        its lag behind the attitude (message times, at most the position age limit) by the last applied thrust
        (``tiltlink.control.prediction``); as sampled when there is no lag or no thrust applied yet."""
        tel = self.tel
        lag = tel.t_att - tel.t_pos
        f = self.thrust
        if f is None or not 0.0 < lag <= max(tel.max_age, tel.max_position_age):
            return tel.p, tel.v
        cfg = self.controller.config
        return predict_translation(tel.p, tel.v, thrust_acceleration(tel.q, f, cfg.mass, cfg.gravity), lag)

    # -- the flight --------------------------------------------------------------------------------------
    def run_until(self, done: Callable[[], bool], timeout: float | None = None) -> bool:
        """Poll and pump until ``done()``; False when ``timeout`` [s] passed first.

        Lockstep: up to ``LOCKSTEP_SPIN`` of non-blocking reads before sleeping in select(), because the peer's
        next step comes within tens of microseconds of our set point, and being woken from select() costs more
        than that here (it was most of the lockstep cycle). Real time sleeps until the next deadline
        (``_run_timed``) unless ``busy_poll``.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        busy = self.opts.busy_poll
        if not (self.event_driven or busy):
            return self._run_timed(done, deadline)
        spin = LOCKSTEP_SPIN if self.lockstep and self.event_driven and not busy else 0.0
        link, pump, clock = self.link, self.pump, time.perf_counter
        wait = 0.0 if busy else 0.002
        while not done():
            if deadline is not None and time.monotonic() >= deadline:
                return False
            if spin:
                poll = link.poll
                end = clock() + spin
                n = poll(0.0)
                while not n and clock() < end:
                    n = poll(0.0)
                pump(n or poll(wait))
            else:
                pump(link.poll(wait))
        return True

    # -- real time: one cycle per timer deadline -----------------------------------------------------------
    def _run_timed(self, done: Callable[[], bool], deadline: float | None) -> bool:
        """``run_until`` in real time: the link sleeps until the next control deadline and then takes everything
        that arrived meanwhile, in arrival order, each sample decoded, checked and stamped with the time it
        arrived (``VehicleLink.take_until``: one wake-up per cycle instead of one per datagram); at the deadline
        one ``pump``: the cycle on the newest telemetry, then the vehicle watch and the log's frames."""
        ticks, pump, take, clock = self.ticks, self.pump, self.link.take_until, time.monotonic
        while not done():
            now = clock()
            if deadline is not None and now >= deadline:
                return False
            take(ticks.next_tick if deadline is None else min(ticks.next_tick, deadline))
            pump(0)
        return True

    def _kick(self) -> None:
        """Lockstep: the peer's clock waits for our set points. Before the first attitude message, send idle
        set points every 2 ms (wall) to start it; later, resend the last set point after 50 ms without telemetry."""
        now = time.monotonic()
        if self.stage not in _WATCHED:
            return
        if not self.tel.have_attitude:
            if now - self.last_trigger_wall > 0.002:
                self.last_trigger_wall = now
                self.link.send_setpoint(self.link.encoder.idle(), 0, False)
        elif now - self.last_trigger_wall > 0.05:
            if self.last_telemetry_wall and now - self.last_telemetry_wall > self.opts.peer_timeout:
                raise PeerLost(
                    f"{self.link.url}: no telemetry for {now - self.last_telemetry_wall:.1f} s although setpoints "
                    f"keep going out (limit {self.opts.peer_timeout:g} s)"
                )
            self.last_trigger_wall = now
            self.cycle(now, now)


__all__ = ["LOCKSTEP_SPIN", "ControlLoop"]
