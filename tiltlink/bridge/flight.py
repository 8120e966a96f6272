"""One flight around the control loop: connect, request telemetry, stream, OFFBOARD, arm, fly the mission, land,
disarm; land where the vehicle is on ``interrupt``.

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
from typing import Any

from tiltlink.bridge.loop import ControlLoop, Stage
from tiltlink.bridge.options import (
    EXIT_HANDSHAKE,
    EXIT_NO_PEER,
    EXIT_PEER_LOST,
    EXIT_USAGE,
    BridgeError,
    Interrupted,
    TelemetryLost,
)
from tiltlink.bridge.stats import FlightStats
from tiltlink.bridge.vehicle_params import VehicleParams
from tiltlink.control.mission import Landing
from tiltlink.control.reentry import Reentry
from tiltlink.link.errors import BadAddress, HeartbeatTimeout, LinkError, OffboardError, PeerLost


class Bridge(ControlLoop):
    """One flight: connect, handshake, fly ``mission``, land, disarm. ``run()`` returns the stats.

    Arguments as ``ControlLoop``: ``Bridge(opts, connect, controller, mission, recorder=None, say=None)``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        ctl = self.controller
        #: the vehicle check and PX4's rate loop (keep / match), restored on every exit path (run's finally)
        self.params = VehicleParams(self.opts, ctl.config.geometry, ctl.gains, self.say, self.rec)

    def _connect(self) -> None:
        # after a loss with --reconnect: wait until the peer is back (or Ctrl-C)
        timeout = self.opts.heartbeat_timeout if not self.reconnects else 365 * 86400.0
        how_long = f"up to {timeout:g} s" if not self.reconnects else "until it is back"
        self.say(f"waiting for {self.link.waiting_for} on {self.link.url} ({how_long})")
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
        self.t_arm = self.clock()
        self.origin = (tel.p[0], tel.p[1], tel.p[2])
        self.stage = Stage.FLYING
        self._segment = (time.monotonic(), self.clock())
        self.say(f"armed; flying {self.mission_name()} from ({tel.p[0]:.2f}, {tel.p[1]:.2f}, {tel.p[2]:.2f}) m")

    def _end_segment(self) -> None:
        """Count the flying since arming or the last resume in the stats."""
        if self._segment is not None:
            wall, clock = self._segment
            self.stats.flight_wall_time += time.monotonic() - wall
            self.stats.flight_time += self.clock() - clock
            self._segment = None

    def mission_name(self) -> str:
        return getattr(self.mission.scenario, "name", "the mission")

    def _flight_done(self) -> bool:
        if self.stage is not Stage.FLYING or self.auto_disarmed:
            return True
        t = self.clock() - (self.t_arm or 0.0)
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
        t = self.clock() - (self.t_arm or 0.0)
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
            self.log.flush(self.link.wire_item)
            self.stats.wall_time = time.monotonic() - self.t_wall0
            self.link.close()
        if self.landing is not None:
            raise Interrupted("interrupted (Ctrl-C or SIGTERM): landed and disarmed")
        return self.stats

    def _fly(self) -> None:
        self._segment: tuple[float, float] | None = None
        while True:
            try:
                if self.stage is Stage.LOST:
                    self._wait_for_vehicle()
                    self._resume()
                else:
                    self._connect()
                    self.params.connect(self.link, self.tick)
                    self._request_streams()
                    self._wait_telemetry(self.opts.heartbeat_timeout)
                    self._handshake()
                self._fly_mission()
                return
            except (PeerLost, TelemetryLost) as exc:
                if not self.opts.reconnect:
                    raise
                self.reconnects += 1
                self.stats.reconnects = self.reconnects
                if self.stage in (Stage.FLYING, Stage.RESUME, Stage.LOST) and not self.simulator:
                    self._lost(exc)
                    continue
                self.say(f"{exc}; waiting to reconnect", "WARN")
                self.link.close()
                self.link = self._new_link()
                self.gate.reset(self.link.idle())
                self.stage, self.armed_local, self.t_arm = Stage.PRESTREAM, False, None
                self.last_trigger_wall = self.last_telemetry_wall = 0.0
                self._last_cycle_clock = -math.inf

    # -- --reconnect mid-flight ------------------------------------------------------------------------------
    def _lost(self, exc: Exception) -> None:
        if self.stage is not Stage.LOST:
            self._end_segment()
            self._t_lost = self.clock()
            if self.stage is Stage.FLYING:  # (RESUME keeps the mission time of the first loss)
                self._mission_t_lost = self.clock() - (self.t_arm or 0.0)
            self.say(f"{exc}; lost control mid-flight: the autopilot's failsafe has the vehicle; waiting for its "
                     "telemetry to resume (Ctrl-C to stop)", "WARN")  # fmt: skip
        self.stage = Stage.LOST
        self.gate.reset(self.link.idle())

    def _wait_for_vehicle(self) -> None:
        """Until the vehicle's telemetry is valid and fresh again (no timeout: the user stops with Ctrl-C)."""
        tel, lockstep = self.tel, self.lockstep

        def fresh() -> bool:
            clock = max(tel.t_att, tel.t_pos, tel.t_clock) if lockstep else time.monotonic()
            return tel.problem(clock, lockstep=lockstep) is None

        self.run_until(fresh)
        self.say(f"telemetry back {self.clock() - self._t_lost:.1f} s after control was lost")
        # what the vehicle's state says now, not before the loss: wait for its next report (heartbeats come at
        # 1 Hz) while streaming set points that hold where it is, in case the autopilot is still in OFFBOARD
        self.stage = Stage.RESUME
        self._last_cycle_clock = -math.inf
        link = self.link
        self._resume_streamed = self.streamed
        seen = link.status_count
        if not self.run_until(lambda: link.status_count > seen, timeout=max(3.0, 2.0 * self.opts.peer_timeout)):
            raise PeerLost("telemetry is back but no report of the vehicle's state (heartbeat) came")
        self.say(f"the vehicle is {'armed' if link.armed else 'disarmed'}, "
                 f"{'in the air' if self._airborne() else 'on the ground'}, {link.mode}")  # fmt: skip

    def _airborne(self) -> bool:
        said = self.link.airborne
        if said is not None:
            return said
        return self.tel.p[2] > self.origin[2] + 0.2  # no landed state from this link: by height above the start

    def _resume(self) -> None:
        link, opts = self.link, self.opts
        if not link.armed:
            raise BridgeError("the vehicle was disarmed while the link was down (the autopilot's failsafe, RC or a "
                              "ground station); not resuming", EXIT_PEER_LOST)  # fmt: skip
        if not self._airborne():
            raise BridgeError("the autopilot landed the vehicle while the link was down (its offboard-loss "
                              "failsafe); not taking off again", EXIT_PEER_LOST)  # fmt: skip
        if not link.offboard:
            n_pre = max(3, int(opts.prestream * opts.control_rate)) - (self.streamed - self._resume_streamed)
            if n_pre > 0:  # streaming since the telemetry came back: what is missing of PX4's "stream first"
                self._prestream(n_pre, timeout=max(10.0, 4 * opts.prestream))
            if not self._airborne():
                raise BridgeError("the autopilot landed the vehicle while the link was down (its offboard-loss "
                                  "failsafe); not taking off again", EXIT_PEER_LOST)  # fmt: skip
            self.say(f"the autopilot left OFFBOARD ({link.mode}) while the link was down: switching to OFFBOARD again")
            link.start_offboard(self.tick)
        tel = self.tel
        t_m = self._mission_t_lost
        self.t_arm = self.clock() - t_m  # the mission goes on from where it was when control was lost
        p = (tel.p[0], tel.p[1], tel.p[2])
        target = (self.landing.reference(t_m) if self.landing is not None else self.mission_reference(t_m)).p
        self.reentry = Reentry(p, 2.0 * math.atan2(tel.q[3], tel.q[0]), t_m, Reentry.duration_for(p, target))
        self.stage = Stage.FLYING
        self._segment = (time.monotonic(), self.clock())
        self.say(f"resumed: mission time {t_m:.1f} s, from ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m, back on the "
                 f"mission's path within {self.reentry.duration:.1f} s")  # fmt: skip

    # -- the flight -------------------------------------------------------------------------------------------
    def _handshake(self) -> None:
        n_pre = max(3, int(self.opts.prestream * self.opts.control_rate))
        self._prestream(n_pre, timeout=max(10.0, 4 * self.opts.prestream))
        self.say(self.rates_report())
        link = self.link
        if self.simulator:
            self.armed_local = True
        elif not link.armed:
            if not self.lockstep:  # a delayed or bad link: say so on the ground rather than after takeoff
                problem = self.tel.problem(time.monotonic())
                if problem is not None:
                    raise TelemetryLost(f"not switching to OFFBOARD: {problem}")
            self.say("switching to OFFBOARD")
            link.start_offboard(self.tick)
            self.say("arming")
            link.arm(self.tick)
        self._start_flying()

    def _fly_mission(self) -> None:
        link = self.link
        self.run_until(self._flight_done)
        self._end_segment()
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


__all__ = ["Bridge"]
