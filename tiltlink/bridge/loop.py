"""The bridge loop: telemetry -> state -> reference -> Controller.step -> set point, with PX4's handshake.

A thin imperative shell around the pure ``Controller.step``, talking to the vehicle only through a
``VehicleLink`` (``tiltlink.link.vehicle``). ``pump(n)`` runs after every poll of the link: a control cycle when
one is due, then the vehicle watch:

- event-driven (``motors`` by default; ``--lockstep`` against the SITL autopilot): a cycle on each new telemetry
  step, the peer's clock advancing one step per set point. For a simulator one cycle per simulator step (the
  link's ``t_clock``, PX4's HIL_SENSOR tick), never two. Staleness is judged on the peer's clock.
- real time (``rates``/``torque-thrust`` by default, as against a real PX4): ``TimerTicks`` at ``rate`` using the
  newest telemetry; staleness is judged on the wall clock.

Safety (``SafetyGate``): a cycle whose telemetry is stale, not finite or not unit, or whose controller output is
not finite, sends no new control: the last safe command is held for ``grace`` seconds, then the stream stops
(so the autopilot's own offboard-loss failsafe takes over) and ``TelemetryLost`` is raised. No proof of life for
``peer_timeout`` (lockstep: no telemetry although set points go out) raises ``PeerLost``; ``reconnect`` waits for
the peer with a new link and flies again. The autopilot leaving OFFBOARD or disarming mid-flight ends the flight
with a clear message (a disarm by PX4's land detector at touchdown is a normal end). ``interrupt()`` (the app
calls it on SIGINT/SIGTERM) switches to a landing reference from where the vehicle is, lands, disarms, and ends
with ``Interrupted`` (exit 130); a second one stops streaming at once.

Every failure raises ``BridgeError`` with one message and an exit code (``EXIT_*``).
"""

from __future__ import annotations

import enum
import math
import sys
import time
from collections.abc import Callable

from tiltlink.bridge.options import (
    EXIT_HANDSHAKE,
    EXIT_NO_PEER,
    EXIT_PEER_LOST,
    BridgeError,
    BridgeOptions,
    Interrupted,
    TelemetryLost,
)
from tiltlink.bridge.safety import SafetyGate
from tiltlink.bridge.scheduler import TimerTicks
from tiltlink.bridge.stats import FlightStats
from tiltlink.control.controller import Controller, ControlOutput, VehicleState, output_is_finite
from tiltlink.control.reference import Landing, Mission, Reference
from tiltlink.link.errors import HeartbeatTimeout, LinkError, OffboardError, PeerLost
from tiltlink.link.state import TelemetryState
from tiltlink.link.vehicle import Commands, VehicleLink
from tiltlink.log.protocol import FlightRecorder, WireRecord
from tiltlink.log.recorder import NullRecorder

#: [s] lockstep: non-blocking reads for the peer's next step this long before sleeping in select() (run_until)
LOCKSTEP_SPIN = 0.001


class Stage(enum.StrEnum):
    PRESTREAM = "prestream"  # set points streamed, not yet flying
    FLYING = "flying"
    LANDED = "landed"
    DONE = "done"


class Bridge:
    """One flight: connect, handshake, fly ``mission``, land, disarm. ``run()`` returns the stats.

    ``connect()`` makes a new, unopened ``VehicleLink`` (called again after a peer loss with ``reconnect``);
    ``controller``: the pure ``Controller``; ``mission``: the references from arming (t = 0) to landing.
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
        self._prev_cycle: tuple[int | None, float] = (None, 0.0)  # (flight clock [ns], wall send time [s])
        self.link = self._new_link()
        self.simulator = self.link.simulator  # we are the autopilot: arm locally, one set point per step
        self.event_driven = self.simulator or opts.lockstep
        self.ticks = TimerTicks(self.period)
        self.gate = SafetyGate(opts.grace, self.link.idle())
        self.stats = FlightStats()
        self.stage = Stage.PRESTREAM
        self.armed_local = False  # simulator: we are the autopilot
        self.streamed = 0
        self.t_arm: float | None = None
        self.origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.landing: Landing | None = None
        self.interrupts = 0
        self.reconnects = 0
        self._last_cycle_clock = -math.inf
        self._n_att_seen = 0
        self._raw_queue: list[tuple[str, int, object]] = []
        self.auto_disarmed = False
        self.next_hello = 0.0
        self.t_wall0 = time.monotonic()
        self.last_trigger_wall = 0.0
        self.last_telemetry_wall = 0.0
        self._time_usec = 0

    @property
    def tel(self) -> TelemetryState:
        return self.link.telemetry

    def _new_link(self) -> VehicleLink:
        link = self.connect()
        if self.rec.enabled:
            link.on_wire = self._record_raw
        return link

    # -- reporting ---------------------------------------------------------------------------------------
    def say(self, text: str, level: str = "INFO") -> None:
        self._say(text)
        self.rec.event(self.t_ns(), level, text)

    def t_ns(self) -> int:
        """The flight clock now [ns] (the peer's clock; 0 before the first attitude sample)."""
        tel = self.tel
        t = tel.t_now if tel.have_attitude else 0.0
        return max(0, int(t * 1e9))

    def _record_raw(self, direction: str, item: object) -> None:
        """Queue a frame for the log; written by ``_flush_raw`` after the set point is out."""
        self._raw_queue.append((direction, self.t_ns(), item))

    def _flush_raw(self) -> None:
        q = self._raw_queue
        if not q:
            return
        log, item_of = self.rec.log_wire, self.link.wire_item
        for direction, t_ns, item in q:
            log(direction, t_ns, WireRecord(*item_of(item)))
        q.clear()

    # -- the per-poll pump -------------------------------------------------------------------------------
    def tick(self, timeout: float) -> None:
        """Poll the link for up to ``timeout`` [s] and pump: what a link calls while it waits for the vehicle."""
        self.pump(self.link.poll(timeout))

    def pump(self, received: int) -> None:
        """After a poll that accepted ``received`` messages: run a control cycle when due; watch the peer."""
        now = time.monotonic()
        tel = self.tel
        link = self.link
        new_att = tel.n_att - self._n_att_seen
        trig = new_att > 0
        if trig:
            self._n_att_seen = tel.n_att
            if new_att > 1:
                self.stats.skipped += new_att - 1  # older attitude samples superseded within this batch
        if self.simulator:
            # one cycle per simulator step: HIL_SENSOR is PX4's lockstep tick, and HIL_STATE_QUATERNION of the same
            # step arriving in a later read must not trigger a second setpoint (the simulator would step twice)
            trig = tel.t_clock > self._last_cycle_clock
        if self.event_driven:
            if trig:
                self.last_trigger_wall = self.last_telemetry_wall = now
                self.cycle(now, now)
            else:
                self._kick()
        elif self.ticks.due(now):
            self.cycle(now, now)
        if self.stage is Stage.FLYING and not self.simulator and not self.auto_disarmed:
            landing = self.landing is not None or self.mission.phase(tel.t_now - (self.t_arm or 0.0)) in (
                "land",
                "done",
            )
            armed = link.armed
            if landing and not armed:
                self.auto_disarmed = True  # PX4's land detector disarmed it (COM_DISARM_LAND): a normal end
                self.say("the autopilot disarmed after touchdown")
            elif not (armed and link.offboard):
                what = "disarmed" if not armed else f"left OFFBOARD ({link.mode})"
                raise BridgeError(
                    f"the autopilot {what} during the flight (failsafe, RC or ground station?); the bridge stopped "
                    "streaming and leaves the vehicle to the autopilot",
                    EXIT_HANDSHAKE,
                )
        if now >= self.next_hello:
            self.next_hello = now + 1.0
            link.keepalive()
        for level, text in link.status_texts():
            self.say(f"autopilot: {text}", level)
        if self._raw_queue:
            self._flush_raw()
        link.check_alive(now, self.opts.peer_timeout)

    def _armed(self) -> bool:
        return self.armed_local if self.simulator else self.link.armed

    def reference(self, t: float) -> tuple[Reference, str]:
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
        """One control cycle: compute (or hold) and send one set point."""
        tel = self.tel
        link = self.link
        stats = self.stats
        stats.cycles += 1
        t_flight = tel.t_now
        self._last_cycle_clock = tel.t_clock
        self._time_usec = int(t_flight * 1e6) if math.isfinite(t_flight) else 0
        armed = self._armed()
        out: ControlOutput | None = None
        if not (self.stage is Stage.FLYING and armed):
            cmds = link.idle()
        else:
            clock = max(tel.t_att, tel.t_pos, tel.t_clock) if self.lockstep else now
            prob = tel.problem(clock, lockstep=self.lockstep)
            cmds_new: Commands | None = None
            if prob is None:
                t0 = time.perf_counter()
                t_rel = t_flight - (self.t_arm or 0.0)
                ref, phase = self.reference(t_rel)
                state = VehicleState(t_rel, tel.p, tel.v, tel.q, tel.w)
                out = self.controller.step(state, ref)
                if output_is_finite(out):
                    cmds_new = link.commands(out)
                else:
                    prob = "controller output not finite"
                    out = None
                stats.compute.append(time.perf_counter() - t0)
            gate = self.gate
            sent = gate.judge(t_flight if self.lockstep else now, cmds_new, prob)
            if gate.note is not None:
                self.say(gate.note, "INFO" if prob is None and sent is not None else "WARN")
            if sent is None:
                raise TelemetryLost(gate.stop_message)
            if gate.held:
                stats.held += 1
            cmds = sent
        t_send = time.monotonic()
        link.send_setpoint(cmds, self._time_usec, armed if self.simulator else True)
        self.streamed += 1
        if out is not None:
            stats.to_send.append(t_send - t_in)
            lat = time.monotonic() - t_in
            stats.latency.append(lat)
            late = (self.ticks.late and not self.event_driven) or lat > self.period
            stats.late += late
            self._account(out, ref, state, phase, cmds, late, t_send)
        if self._raw_queue:
            self._flush_raw()

    def _account(
        self,
        out: ControlOutput,
        ref: Reference,
        state: VehicleState,
        phase: str,
        cmds: Commands,
        late: bool,
        t_send: float,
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
        if not rec.enabled:
            return
        t_ns = self.t_ns()  # the flight clock: the peer's (simulated, in lockstep) time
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
        next step comes within tens of microseconds of our set point, and being woken from select() costs more
        than that here (it was most of the lockstep cycle). Real time sleeps in select() unless ``busy_poll``.
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        busy, timer = self.opts.busy_poll, not self.event_driven
        spin = LOCKSTEP_SPIN if self.lockstep and self.event_driven and not busy else 0.0
        link, pump, ticks = self.link, self.pump, self.ticks
        clock = time.perf_counter
        while not done():
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return False
            if busy:
                wait = 0.0
            elif timer:  # sleep until the next tick, waking for telemetry meanwhile
                wait = ticks.wait(now)
            else:
                wait = 0.002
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

    def _kick(self) -> None:
        """Lockstep: the peer's clock waits for our set points. Before the first attitude message, send idle
        set points every 2 ms (wall) to start it; later, resend the last set point after 50 ms without telemetry."""
        now = time.monotonic()
        if self.stage not in (Stage.PRESTREAM, Stage.FLYING):
            return
        if not self.tel.have_attitude:
            if now - self.last_trigger_wall > 0.002:
                self.last_trigger_wall = now
                link = self.link
                link.send_setpoint(link.idle(), 0, False)
        elif now - self.last_trigger_wall > 0.05:
            if self.last_telemetry_wall and now - self.last_telemetry_wall > self.opts.peer_timeout:
                raise PeerLost(
                    f"{self.link.url}: no telemetry for {now - self.last_telemetry_wall:.1f} s although setpoints "
                    f"keep going out (limit {self.opts.peer_timeout:g} s)"
                )
            self.last_trigger_wall = now
            self.cycle(now, now)

    def _connect(self) -> None:
        # after a loss with --reconnect: wait until the peer is back (or Ctrl-C)
        timeout = self.opts.heartbeat_timeout if not self.reconnects else 365 * 86400.0
        self.say(self.link.open(timeout))
        now = time.monotonic()
        self.link.mark_alive(now)
        self.last_telemetry_wall = now
        self._n_att_seen = self.tel.n_att

    def _request_streams(self) -> None:
        rate = self.opts.telemetry_rate or self.opts.control_rate
        for warning in self.link.request_telemetry(rate, self.tick):
            self.say(warning, "WARN")

    def _wait_telemetry(self, timeout: float) -> None:
        def ok() -> bool:
            return self.tel.have_attitude and self.tel.have_position

        if not self.run_until(ok, timeout):
            rates = self.link.rates()
            raise BridgeError(
                f"no attitude and position telemetry from {self.link.url} within {timeout:g} s "
                f"(received: {rates or 'nothing'}). {self.link.telemetry_needed}",
                EXIT_NO_PEER,
            )

    def _prestream(self, count: int, timeout: float) -> None:
        """Stream at least ``count`` set points before asking for OFFBOARD (PX4 wants > 2 Hz beforehand)."""
        start = self.streamed
        if not self.run_until(lambda: self.streamed - start >= count, timeout):
            raise OffboardError(
                "NO_SETPOINT_SET",
                f"could not stream {count} setpoints within {timeout:g} s (sent {self.streamed - start}): "
                "no valid telemetry to compute them from? Check the telemetry rates reported above.",
            )

    def _start_flying(self) -> None:
        tel = self.tel
        self.t_arm = tel.t_now
        self.origin = (tel.p[0], tel.p[1], tel.p[2])
        self.stage = Stage.FLYING
        self.say(f"armed; flying {self.mission_name()} from ({tel.p[0]:.2f}, {tel.p[1]:.2f}, {tel.p[2]:.2f}) m")

    def mission_name(self) -> str:
        return getattr(self.mission.scenario, "name", "the mission")

    def _flight_done(self) -> bool:
        if self.stage is not Stage.FLYING or self.auto_disarmed:
            return True
        t = self.tel.t_now - (self.t_arm or 0.0)
        if self.landing is not None:
            z_ground = self.landing.ground
            return self.tel.p[2] < z_ground + 0.05 and abs(self.tel.v[2]) < 0.2 and t - self.landing.t0 > 0.5
        return self.mission.phase(t) == "done"

    def interrupt(self, what: str = "Ctrl-C") -> None:
        """A stop request (the app calls this on SIGINT / SIGTERM): the first, while flying, lands where the
        vehicle is and disarms; a second one, or one before flying, raises KeyboardInterrupt (stop at once)."""
        self.interrupts += 1
        if self.interrupts >= 2 or self.stage is not Stage.FLYING:
            raise KeyboardInterrupt
        tel = self.tel
        t = tel.t_now - (self.t_arm or 0.0)
        yaw = 2.0 * math.atan2(tel.q[3], tel.q[0])
        self.landing = Landing(tel.p, yaw, t, self.opts.land_speed, self.origin[2])
        self._say(f"{what}: landing where we are, then disarming (again to stop streaming at once)")

    def run(self) -> FlightStats:
        """Fly the whole mission. Raises BridgeError (with .code) on every failure path."""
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
                self.gate.reset(self.link.idle())
                self.stage, self.armed_local, self.t_arm = Stage.PRESTREAM, False, None
                self.last_trigger_wall = self.last_telemetry_wall = 0.0
                self._last_cycle_clock = -math.inf

    def _handshake_and_fly(self) -> None:
        n_pre = max(3, int(self.opts.prestream * self.opts.control_rate))
        self._prestream(n_pre, timeout=max(10.0, 4 * self.opts.prestream))
        self.say(self.rates_report())
        link = self.link
        if self.simulator:
            self.armed_local = True
        elif not link.armed:
            self.say("switching to OFFBOARD")
            link.start_offboard(self.tick)
            self.say("arming")
            link.arm(self.tick)
        self._start_flying()
        t_wall_arm, t_arm = time.monotonic(), self.tel.t_now
        self.run_until(self._flight_done)
        self.stats.flight_wall_time += time.monotonic() - t_wall_arm
        self.stats.flight_time += self.tel.t_now - t_arm
        self.stage = Stage.LANDED
        if self.simulator:
            self.armed_local = False
            start = self.streamed
            self.run_until(lambda: self.streamed - start >= 5, timeout=2.0)
            self.say("landed; motors stopped (disarmed)")
        else:
            if not self.auto_disarmed:
                self.say("disarming")
                link.disarm(self.tick)
            self.say("landed and disarmed")
        self.stage = Stage.DONE
        self.say(f"{self.rates_report()}; ignored {link.ignored} messages from other systems")

    def rates_report(self) -> str:
        """What arrives, against what was asked for: wall-clock Hz, and per second of the peer's clock."""
        return self.link.rates_report(self.opts.telemetry_rate or self.opts.control_rate)


__all__ = ["LOCKSTEP_SPIN", "Bridge", "Stage"]
