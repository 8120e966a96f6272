"""One flight around the control loop: connect, request telemetry, stream, OFFBOARD, arm, fly the mission, land,
disarm; land where the vehicle is on ``interrupt`` (the app calls it on SIGINT/SIGTERM: a landing reference from
where the vehicle is, land, disarm, then ``Interrupted``, exit 130; a second one stops streaming at once).

``--reconnect`` (``opts.reconnect``): what a user expects after a link blackout mid-flight is that the flight
goes on. When control is lost while flying (telemetry stale or the peer silent), the bridge stops streaming (the
autopilot's own offboard-loss failsafe has the vehicle: PX4 holds, returns or lands after COM_OF_LOSS_T), keeps
the link and waits, for as long as it takes (Ctrl-C stops), for valid fresh telemetry. Then:

- the vehicle disarmed, or on the ground (its failsafe landed it): the flight is over, exit 4, no new takeoff;
- still airborne: stream set points that hold where it is, ask for OFFBOARD again if the autopilot left it
  (PX4 wants the stream first), and go on with the mission from the mission time of the loss, from where the
  vehicle is: a ``Reentry`` reference blends from its position, at rest, into the mission's reference (no jump).

Before flying (handshake) and against a simulator (we are its autopilot) a loss starts over with a new link.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from tiltlink.bridge.loop import ControlLoop
from tiltlink.bridge.options import (
    EXIT_HANDSHAKE,
    EXIT_NO_PEER,
    EXIT_PEER_LOST,
    EXIT_USAGE,
    BridgeError,
    BridgeOptions,
    Interrupted,
    TelemetryLost,
)
from tiltlink.bridge.stages import Event, Stage
from tiltlink.bridge.stats import FlightStats
from tiltlink.bridge.vehicle_params import VehicleParams
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Landing, Mission
from tiltlink.control.reentry import Reentry
from tiltlink.link.errors import BadAddress, HeartbeatTimeout, LinkError, OffboardError, PeerLost
from tiltlink.link.state import TelemetryState
from tiltlink.link.vehicle import VehicleLink
from tiltlink.log import FlightRecorder

#: looked up once: ``_flight_done`` runs every cycle (a 3.11 Enum member lookup costs ~0.4 us)
_FLYING = Stage.FLYING


class Bridge:
    """One flight: connect, handshake, fly ``mission``, land, disarm. ``run()`` returns the stats.

    The per-cycle machinery is ``loop`` (a `ControlLoop` over the same arguments); this class is the sequence
    around it, moving its stage on through `tiltlink.bridge.stages`.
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
        self.mission = mission
        self.loop = ControlLoop(opts, connect, controller, mission, recorder, say)
        #: the vehicle check and PX4's rate loop (keep / match), restored on every exit path (run's finally)
        self.params = VehicleParams(opts, controller.config.geometry, controller.gains, self.say, self.loop.rec)
        self.reconnects = 0
        self._segment: tuple[float, float] | None = None  # (wall, flight clock) [s] since arming or the resume
        self._t_lost = 0.0  # flight clock [s] when control was lost
        self._mission_t_lost = 0.0  # mission time [s] when control was lost (what a resume goes on from)
        self._resume_streamed = 0  # set points streamed when the telemetry came back

    # -- what the application and the tests read ------------------------------------------------------------
    @property
    def link(self) -> VehicleLink:
        return self.loop.link

    @property
    def tel(self) -> TelemetryState:
        return self.loop.tel

    @property
    def stats(self) -> FlightStats:
        return self.loop.stats

    @property
    def stage(self) -> Stage:
        return self.loop.stage

    @property
    def t_arm(self) -> float | None:
        """Flight clock [s] at arming (mission time zero), None before."""
        return self.loop.t_arm

    @property
    def landing(self) -> Landing | None:
        """The way down after an interrupt, None without one."""
        return self.loop.landing

    def t_ns(self) -> int:
        """The log time now [ns]."""
        return self.loop.t_ns()

    def say(self, text: str, level: str = "INFO") -> None:
        self.loop.say(text, level)

    def _connect(self) -> None:
        # after a loss with --reconnect: wait until the peer is back (or Ctrl-C)
        timeout = self.opts.heartbeat_timeout if not self.reconnects else 365 * 86400.0
        how_long = f"up to {timeout:g} s" if not self.reconnects else "until it is back"
        self.say(f"waiting for {self.link.waiting_for} on {self.link.url} ({how_long})")
        self.say(self.link.open(timeout))
        self.loop.opened()

    def _request_streams(self) -> None:
        rate = self.opts.telemetry_rate or self.opts.control_rate
        for warning in self.link.request_telemetry(rate, self.loop.tick):
            self.say(warning, "WARN")

    def _wait_telemetry(self, timeout: float) -> None:
        def ok() -> bool:
            return self.tel.have_attitude and self.tel.have_position

        if not self.loop.run_until(ok, timeout):
            rates = self.link.rates()
            raise BridgeError(
                f"no attitude and position telemetry from {self.link.url} within {timeout:g} s "
                f"(received: {rates or 'nothing'}). {self.link.telemetry_needed}",
                EXIT_NO_PEER,
            )

    def _prestream(self, count: int, timeout: float) -> None:
        """Stream at least ``count`` set points before asking for OFFBOARD (PX4 wants > 2 Hz beforehand)."""
        loop = self.loop
        start = loop.streamed
        if not loop.run_until(lambda: loop.streamed - start >= count, timeout):
            raise OffboardError(
                "NO_SETPOINT_SET",
                f"could not stream {count} setpoints within {timeout:g} s (sent {loop.streamed - start}): "
                "no valid telemetry to compute them from? Check the telemetry rates reported above.",
            )

    def _start_flying(self) -> None:
        loop, tel = self.loop, self.tel
        loop.t_arm = loop.clock()
        loop.origin = (tel.p[0], tel.p[1], tel.p[2])
        loop.advance(Event.ARMED)
        self._segment = (time.monotonic(), loop.clock())
        self.say(f"armed; flying {self.mission_name()} from ({tel.p[0]:.2f}, {tel.p[1]:.2f}, {tel.p[2]:.2f}) m")

    def _end_segment(self) -> None:
        """Count the flying since arming or the last resume in the stats."""
        if self._segment is not None:
            wall, clock = self._segment
            self.stats.flight_wall_time += time.monotonic() - wall
            self.stats.flight_time += self.loop.clock() - clock
            self._segment = None

    def mission_name(self) -> str:
        return getattr(self.mission.scenario, "name", "the mission")

    def _flight_done(self) -> bool:
        loop = self.loop
        if loop.stage is not _FLYING:  # (DONE: the autopilot disarmed it after touchdown)
            return True
        t = loop.clock() - (loop.t_arm or 0.0)
        landing = loop.landing
        if landing is not None:
            return self.tel.p[2] < landing.ground + 0.05 and abs(self.tel.v[2]) < 0.2 and t - landing.t0 > 0.5
        return self.mission.phase(t) == "done"

    def interrupt(self, what: str = "Ctrl-C") -> None:
        """A stop request (the app calls this on SIGINT / SIGTERM): the first, while flying, lands where the
        vehicle is and disarms; a second one, or one before flying, raises KeyboardInterrupt (stop at once)."""
        loop = self.loop
        if loop.stage is not Stage.FLYING or loop.landing is not None:
            raise KeyboardInterrupt
        tel = self.tel
        t = loop.clock() - (loop.t_arm or 0.0)
        yaw = 2.0 * math.atan2(tel.q[3], tel.q[0])
        loop.landing = Landing(tel.p, yaw, t, self.opts.land_speed, loop.origin[2])
        loop.announce(f"{what}: landing where we are, then disarming (again to stop streaming at once)")

    def run(self) -> FlightStats:
        """Fly the whole mission. Raises BridgeError (with .code) on every failure path."""
        self.loop.t_wall0 = time.monotonic()
        try:
            self._fly()
        except HeartbeatTimeout as exc:
            raise BridgeError(str(exc), EXIT_NO_PEER) from None
        except PeerLost as exc:
            raise BridgeError(f"peer lost: {exc}; stopped", EXIT_PEER_LOST) from None
        except OffboardError as exc:
            raise BridgeError(f"handshake failed ({exc.result}): {exc}", EXIT_HANDSHAKE) from None
        except BadAddress as exc:
            raise BridgeError(str(exc), EXIT_USAGE) from None
        except LinkError as exc:
            raise BridgeError(str(exc), EXIT_NO_PEER) from None
        except KeyboardInterrupt:
            raise Interrupted(
                "interrupted: stopped streaming setpoints at once (the autopilot's failsafe takes over)"
            ) from None
        finally:
            try:
                self.params.restore()
            except (Exception, KeyboardInterrupt) as exc:  # never mask the flight's own outcome
                hint = f" (tiltlink px4-params restore {self.opts.params_file})" if self.opts.params_file else ""
                self.say(f"restoring PX4's parameters failed: {type(exc).__name__}: {exc}{hint}", "ERROR")
            if self.loop.rec.enabled:
                self.loop.log.frames(self.link)
            self.stats.wall_time = time.monotonic() - self.loop.t_wall0
            self.link.close()
        if self.landing is not None:
            raise Interrupted("interrupted (Ctrl-C or SIGTERM): landed and disarmed")
        return self.stats

    def _fly(self) -> None:
        loop = self.loop
        while True:
            try:
                if loop.stage is Stage.LOST:
                    self._wait_for_vehicle()
                    self._resume()
                else:
                    self._connect()
                    self.params.connect(self.link, loop.tick)
                    self._request_streams()
                    self._wait_telemetry(self.opts.heartbeat_timeout)
                    self._handshake()
                self._fly_mission()
                return
            except (PeerLost, TelemetryLost) as exc:
                if not self.opts.reconnect or loop.stage in (Stage.LANDED, Stage.DONE):  # (on the ground: over)
                    raise
                self.reconnects += 1
                self.stats.reconnects = self.reconnects
                if loop.stage in (Stage.FLYING, Stage.RESUME, Stage.LOST) and not loop.simulator:
                    self._lost(exc)
                    continue
                self.say(f"{exc}; waiting to reconnect", "WARN")
                loop.restart()

    # -- --reconnect mid-flight ------------------------------------------------------------------------------
    def _lost(self, exc: Exception) -> None:
        loop = self.loop
        if loop.stage is not Stage.LOST:
            self._end_segment()
            self._t_lost = loop.clock()
            if loop.stage is Stage.FLYING:  # (RESUME keeps the mission time of the first loss)
                self._mission_t_lost = loop.clock() - (loop.t_arm or 0.0)
            self.say(f"{exc}; lost control mid-flight: the autopilot's failsafe has the vehicle; waiting for its "
                     "telemetry to resume (Ctrl-C to stop)", "WARN")  # fmt: skip
        loop.advance(Event.LOST)
        loop.gate.reset(self.link.encoder.idle())

    def _wait_for_vehicle(self) -> None:
        """Until the vehicle's telemetry is valid and fresh again (no timeout: the user stops with Ctrl-C)."""
        loop, tel, lockstep = self.loop, self.tel, self.loop.lockstep

        def fresh() -> bool:
            clock = max(tel.t_att, tel.t_pos, tel.t_clock) if lockstep else time.monotonic()
            return tel.problem(clock, lockstep=lockstep) is None

        loop.run_until(fresh)
        self.say(f"telemetry back {loop.clock() - self._t_lost:.1f} s after control was lost")
        # what the vehicle's state says now, not before the loss: wait for its next report (heartbeats come at
        # 1 Hz) while streaming set points that hold where it is, in case the autopilot is still in OFFBOARD
        loop.advance(Event.TELEMETRY_BACK)
        loop.next_step_triggers()
        link = self.link
        self._resume_streamed = loop.streamed
        seen = link.status_count
        if not loop.run_until(lambda: link.status_count > seen, timeout=max(3.0, 2.0 * self.opts.peer_timeout)):
            raise PeerLost("telemetry is back but no report of the vehicle's state (heartbeat) came")
        self.say(f"the vehicle is {'armed' if link.armed else 'disarmed'}, "
                 f"{'in the air' if self._airborne() else 'on the ground'}, {link.mode}")  # fmt: skip

    def _airborne(self) -> bool:
        said = self.link.airborne
        if said is not None:
            return said
        return self.tel.p[2] > self.loop.origin[2] + 0.2  # no landed state from this link: by height above the start

    def _resume(self) -> None:
        loop, link, opts = self.loop, self.link, self.opts
        if not link.armed:
            raise BridgeError("the vehicle was disarmed while the link was down (the autopilot's failsafe, RC or a "
                              "ground station); not resuming", EXIT_PEER_LOST)  # fmt: skip
        if not self._airborne():
            raise BridgeError("the autopilot landed the vehicle while the link was down (its offboard-loss "
                              "failsafe); not taking off again", EXIT_PEER_LOST)  # fmt: skip
        if not link.offboard:
            n_pre = max(3, int(opts.prestream * opts.control_rate)) - (loop.streamed - self._resume_streamed)
            if n_pre > 0:  # streaming since the telemetry came back: what is missing of PX4's "stream first"
                self._prestream(n_pre, timeout=max(10.0, 4 * opts.prestream))
            if not self._airborne():
                raise BridgeError("the autopilot landed the vehicle while the link was down (its offboard-loss "
                                  "failsafe); not taking off again", EXIT_PEER_LOST)  # fmt: skip
            self.say(f"the autopilot left OFFBOARD ({link.mode}) while the link was down: switching to OFFBOARD again")
            link.start_offboard(loop.tick)
        tel = self.tel
        t_m = self._mission_t_lost
        loop.t_arm = loop.clock() - t_m  # the mission goes on from where it was when control was lost
        p = (tel.p[0], tel.p[1], tel.p[2])
        target = (loop.landing.reference(t_m) if loop.landing is not None else loop.mission_reference(t_m)).p
        reentry = Reentry(p, 2.0 * math.atan2(tel.q[3], tel.q[0]), t_m, Reentry.duration_for(p, target))
        loop.reentry = reentry
        loop.advance(Event.RESUMED)
        self._segment = (time.monotonic(), loop.clock())
        self.say(f"resumed: mission time {t_m:.1f} s, from ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m, back on the "
                 f"mission's path within {reentry.duration:.1f} s")  # fmt: skip

    # -- the flight -------------------------------------------------------------------------------------------
    def _handshake(self) -> None:
        n_pre = max(3, int(self.opts.prestream * self.opts.control_rate))
        self._prestream(n_pre, timeout=max(10.0, 4 * self.opts.prestream))
        self.say(self.rates_report())
        loop, link = self.loop, self.link
        if not loop.simulator and not link.armed:  # (against a simulator the bridge arms it: FLYING)
            if not loop.lockstep:  # a delayed or bad link: say so on the ground rather than after takeoff
                problem = self.tel.problem(time.monotonic())
                if problem is not None:
                    raise TelemetryLost(f"not switching to OFFBOARD: {problem}")
            self.say("switching to OFFBOARD")
            link.start_offboard(loop.tick)
            self.say("arming")
            link.arm(loop.tick)
        self._start_flying()

    def _fly_mission(self) -> None:
        loop, link = self.loop, self.link
        loop.run_until(self._flight_done)
        self._end_segment()
        if loop.stage is Stage.FLYING:  # (else DONE: the autopilot disarmed it after touchdown)
            loop.advance(Event.TOUCHDOWN)
            if loop.simulator:  # LANDED: disarmed, idle set points stop the motors
                start = loop.streamed
                loop.run_until(lambda: loop.streamed - start >= 5, timeout=2.0)
            else:
                self.say("disarming")
                link.disarm(loop.tick)
            loop.advance(Event.DISARMED)
        self.say("landed; motors stopped (disarmed)" if loop.simulator else "landed and disarmed")
        self.say(f"{self.rates_report()}; ignored {link.ignored} messages from other systems")

    def rates_report(self) -> str:
        """What arrives, against what was asked for: wall-clock Hz, and per second of the peer's clock."""
        return self.link.rates_report(self.opts.telemetry_rate or self.opts.control_rate)


__all__ = ["Bridge"]
