"""One flight around the control loop: connect, request telemetry, stream, OFFBOARD, arm, fly the mission, land,
disarm; reconnect after a peer loss when asked; land where the vehicle is on ``interrupt``."""

from __future__ import annotations

import math
import time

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
from tiltlink.control.reference import Landing
from tiltlink.link.errors import BadAddress, HeartbeatTimeout, LinkError, OffboardError, PeerLost


class Bridge(ControlLoop):
    """One flight: connect, handshake, fly ``mission``, land, disarm. ``run()`` returns the stats.

    Arguments as ``ControlLoop``: ``Bridge(opts, connect, controller, mission, recorder=None, say=None)``.
    """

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
        self.t_arm = self.clock()
        self.origin = (tel.p[0], tel.p[1], tel.p[2])
        self.stage = Stage.FLYING
        self.say(f"armed; flying {self.mission_name()} from ({tel.p[0]:.2f}, {tel.p[1]:.2f}, {tel.p[2]:.2f}) m")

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
            self.log.flush(self.link.wire_item)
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
        t_wall_arm, t_arm = time.monotonic(), self.clock()
        self.run_until(self._flight_done)
        self.stats.flight_wall_time += time.monotonic() - t_wall_arm
        self.stats.flight_time += self.clock() - t_arm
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
