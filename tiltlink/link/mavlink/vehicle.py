"""``MavlinkLink``: the ``VehicleLink`` over MAVLink, to PX4 (offboard link, UDP 14540) or to a PX4 simulator
(HIL over TCP 4560, where tiltlink plays the autopilot).

Composed of the transport (``transport.Link``: sockets, framing, filtering, delivery), the connection above it
(``inbox.Connection``: routes what the vehicle says, runs COMMAND_LONG/ACK), the telemetry decoder
(``telemetry.Telemetry``, which converts NED/FRD once), the set-point encoder (``outputs.OutputEncoder``) and the
handshake's command channel (``offboard.MavlinkCommandChannel``, run by ``tiltlink.link.handshake_driver``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from tiltlink.control.geometry import Geometry
from tiltlink.link.arrival import poll_until, sleep_and_drain
from tiltlink.link.errors import PeerLost
from tiltlink.link.handshake_driver import OffboardStepsOverChannel
from tiltlink.link.mavlink import streams
from tiltlink.link.mavlink.inbox import ROUTED_IDS, Connection
from tiltlink.link.mavlink.offboard import MavlinkCommandChannel, is_armed, is_offboard
from tiltlink.link.mavlink.outputs import OutputEncoder
from tiltlink.link.mavlink.params import ParamClient
from tiltlink.link.mavlink.records import RecordBuilder, wire_record
from tiltlink.link.mavlink.streams import telemetry_plan
from tiltlink.link.mavlink.telemetry import RAW_IDS, Telemetry
from tiltlink.link.mavlink.transport import Link, LinkError
from tiltlink.link.serial_port import SerialPort
from tiltlink.link.state import TelemetryLimits
from tiltlink.link.vehicle import Commands, Tick
from tiltlink.link.wire_tap import WireTap
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.record import WireEvent
from tiltlink.wire.signing import Signing, wall_timestamp

#: where the vehicle usually is, per output mode
DEFAULT_CONNECT = {
    "motors": "tcp:127.0.0.1:4560",
    "torque-thrust": "udpin:127.0.0.1:14540",
    "rates": "udpin:127.0.0.1:14540",
}


class MavlinkLink(OffboardStepsOverChannel):
    """One PX4 autopilot (``rates``, ``torque-thrust``) or simulator (``motors``) over MAVLink.

    ``output``: motors | torque-thrust | rates; ``geometry``: the vehicle's rotors (normalizations);
    ``url``: pymavlink-style connection string (``DEFAULT_CONNECT`` when None); ``target_system`` /
    ``target_component`` (0 = any): whom to listen to; ``max_rate`` [rad/s]: rates-mode clamp; ``lockstep``:
    the peer's clock advances one step per set point; ``max_age`` / ``max_position_age`` [s]: attitude /
    position staleness limits.
    ``signing_key`` (32 bytes): MAVLink 2 signing on this link (``signing``: what is checked and counted).
    """

    connect_note = ""  # said after the open line (a serial port's bandwidth budget, set by the factory)

    def __init__(
        self,
        output: str,
        geometry: Geometry,
        url: str | None = None,
        target_system: int = 1,
        target_component: int = 0,
        max_rate: float = 30.0,
        lockstep: bool = True,
        max_age: float = 0.05,
        max_position_age: float = 0.1,
        limits: TelemetryLimits | None = None,
        signing_key: bytes | None = None,
    ) -> None:
        self.output = output
        self.simulator = output == "motors"
        self.lockstep_clock = self.simulator  # HIL_SENSOR / HIL_STATE_QUATERNION carry the step time
        self.timesync = not (self.simulator or lockstep)  # real time against an autopilot: its clock offset
        self.encoder = OutputEncoder(output, geometry, target_system, target_component or 1, max_rate, lockstep)
        self.transport = Link(
            url or DEFAULT_CONNECT[output],
            target_system,
            target_component,
            raw_ids=RAW_IDS,
            decode_ids=ROUTED_IDS,
            any_message_is_alive=self.simulator,
            signing=Signing(signing_key, wall_timestamp(time.time())) if signing_key is not None else None,
        )
        self.url = self.transport.url
        self.target_system = int(target_system)
        self.telemetry = Telemetry(max_age=max_age, limits=limits, max_position_age=max_position_age)
        self.conn = Connection(self.transport, self.telemetry)
        self.waiting_for = (
            "the simulator's first message" if self.simulator else f"a heartbeat from system {target_system}"
        )
        self._telemetry_needed = (
            "The bridge needs ATTITUDE_QUATERNION + LOCAL_POSITION_NED (or ODOMETRY) from an autopilot, "
            "HIL_STATE_QUATERNION from a simulator."
        )
        self._texts_seen = 0
        self.setpoints_sent = 0  # the handshake's OFFBOARD waits for the stream
        self._conflicts_said: set[tuple[str, int]] = set()
        self._status_of: Any = None  # the HEARTBEAT ``_armed`` and ``_offboard`` were read from
        self._armed = self._offboard = False
        self._streams_changed: list[int] = []  # ids whose SET_MESSAGE_INTERVAL PX4 accepted (restored at close)

    # -- connection ----------------------------------------------------------------------------------------
    @property
    def ignored(self) -> int:
        return self.transport.ignored

    @property
    def telemetry_needed(self) -> str:
        """What the bridge needs, and why it may not come (an autopilot that signs drops our unsigned frames)."""
        if self.transport.signing is None and self.transport.peer_signs:
            return (self._telemetry_needed + " The autopilot signs its frames and may drop our unsigned requests: "
                    "give tiltlink its key with --signing-key.")  # fmt: skip
        return self._telemetry_needed

    @property
    def signing(self) -> Signing | None:
        """The link's signing state (``--signing-key``): counts of accepted and rejected frames; None without."""
        return self.transport.signing

    @property
    def sent(self) -> int:
        return self.transport.sent

    @property
    def ignored_from(self) -> dict[tuple[int, int], int]:
        return self.transport.ignored_from

    @property
    def heartbeat_component(self) -> int | None:
        return self.transport.heartbeat_component

    def open(self, timeout: float) -> str:
        self.conn.open(timeout=timeout)
        hb = self.conn.wait_heartbeat(timeout)
        return (f"{hb.get_type()} from system {hb.get_srcSystem()}/{hb.get_srcComponent()} on {self.url}"
                f"{self.connect_note}")  # fmt: skip

    def close(self) -> None:
        if self.conn.transport.sock is not None:
            self._restore_streams()
        self.conn.close()

    def request_telemetry(self, rate_hz: float, tick: Tick) -> list[str]:
        warnings: list[str] = []
        conn = self.conn
        if self.simulator:  # PX4 itself asks its simulator this way and expects no answer
            msg_id = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
            conn.send(
                mavlink.MAVLink_command_long_message(
                    self.target_system, conn.target_component or 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                    msg_id, 1e6 / rate_hz, 0, 0, 0, 0, 0,
                )
            )  # fmt: skip
            return warnings
        for msg_id, hz in telemetry_plan(rate_hz).items():
            if msg_id == streams.ODOMETRY and streams.LOCAL_POSITION_NED not in self._streams_changed:
                continue  # LOCAL_POSITION_NED was refused: ODOMETRY is the position source, keep it
            name = mavlink.mavlink_map[msg_id].msgname
            what = f"{name} at {hz:g} Hz" if hz > 0 else f"{name} off"
            try:
                result = conn.request_interval(msg_id, hz, tick=tick)
            except LinkError:
                result = None
            if result != mavlink.MAV_RESULT_ACCEPTED:
                if hz > 0:  # a stream left on costs CPU, not safety: no warning for those
                    why = "no answer" if result is None else f"refused (result {result})"
                    warnings.append(f"SET_MESSAGE_INTERVAL {what}: {why}")
                continue
            self._streams_changed.append(msg_id)
        return warnings

    def _restore_streams(self) -> None:
        """PX4's default rate (interval 0) for every stream ``request_telemetry`` changed; not waited for."""
        conn = self.conn
        for msg_id in self._streams_changed:
            try:
                conn.send(
                    mavlink.MAVLink_command_long_message(
                        self.target_system, conn.target_component or 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                        msg_id, streams.RESTORE_INTERVAL_US, 0, 0, 0, 0, 0,
                    )
                )  # fmt: skip
            except (OSError, LinkError):
                break  # the peer is gone: nothing to restore
        self._streams_changed = []

    # -- receiving -----------------------------------------------------------------------------------------
    def poll(self, timeout: float) -> int:
        sock = self.transport.sock
        if type(sock) is SerialPort and sock.fd is None:
            sock.revive()  # a serial port that went away: open it again when it is back (--reconnect)
        return len(self.conn.poll(timeout))  # the connection routes them, telemetry included

    def take_until(self, end: float) -> int:
        """UDP: sleep to ``end``, then drain, each message with the kernel's receive time. A byte stream (TCP,
        serial) has no time per message: it is read as it arrives, so the read time is its arrival time."""
        if not self.transport.rx_stamped:
            return poll_until(self.poll, end)
        drain = self.conn.drain
        return sleep_and_drain(lambda: len(drain()), end)

    def check_alive(self, now: float, timeout: float) -> None:
        conn = self.transport
        if conn.last_heartbeat and now - conn.last_heartbeat > timeout:  # (``heartbeat_age``)
            raise PeerLost(
                f"no {'message' if self.simulator else 'heartbeat'} from system {self.target_system} on "
                f"{self.url} for {conn.heartbeat_age(now):.1f} s (limit {timeout:g} s)"
            )

    def mark_alive(self, now: float) -> None:
        self.transport.last_heartbeat = now

    @property
    def armed(self) -> bool:
        hb = self.conn.heartbeat
        if hb is not self._status_of:
            self._read_status(hb)
        return self._armed

    @property
    def offboard(self) -> bool:
        hb = self.conn.heartbeat
        if hb is not self._status_of:
            self._read_status(hb)
        return self._offboard

    def _read_status(self, hb: Any) -> None:
        """Arming and OFFBOARD from the newest HEARTBEAT, read once per heartbeat (the loop asks every cycle)."""
        self._status_of, self._armed, self._offboard = hb, is_armed(hb), is_offboard(hb)

    @property
    def status_count(self) -> int:
        return self.conn.heartbeats

    @property
    def airborne(self) -> bool | None:
        state = self.conn.landed_state  # EXTENDED_SYS_STATE: 0 undefined, 1 on ground, 2 in air, 3 takeoff, 4 landing
        return None if state is None or state == 0 else state != mavlink.MAV_LANDED_STATE_ON_GROUND

    @property
    def mode(self) -> str:
        hb = self.conn.heartbeat
        return "no heartbeat" if hb is None else f"custom_mode 0x{hb.custom_mode:08x}"

    def status_texts(self) -> Sequence[tuple[str, str]]:
        texts = self.conn.statustexts
        conn = self.transport
        if len(texts) <= self._texts_seen and len(conn.conflicts) <= len(self._conflicts_said):
            return ()
        new = texts[self._texts_seen :]
        self._texts_seen = len(texts)
        warn = mavlink.MAV_SEVERITY_WARNING
        out = [("WARN" if sev <= warn else "INFO", text) for sev, text in new]
        for addr in conn.conflicts:
            if addr not in self._conflicts_said:
                self._conflicts_said.add(addr)
                out.append(("WARN", f"system id conflict: {addr[0]}:{addr[1]} also claims system "
                            f"{self.target_system}; ignored (the vehicle is {conn.locked[0]}:{conn.locked[1]})"))  # type: ignore[index]  # fmt: skip
        return out

    # -- sending -------------------------------------------------------------------------------------------
    def send_setpoint(self, commands: Commands, time_usec: int, armed: bool) -> None:
        enc = self.encoder
        self.transport.send_frame(enc.packer, enc.wire(commands, time_usec, armed))
        self.setpoints_sent += 1

    def keepalive(self) -> None:
        self.transport.send_heartbeat()
        if self.timesync:  # about once a second: the autopilot's clock offset (TelemetryState.clock)
            t_ns = time.monotonic_ns()
            self.telemetry.clock.request(t_ns)
            self.conn.send(mavlink.MAVLink_timesync_message(0, t_ns))

    # -- handshake -----------------------------------------------------------------------------------------
    def command_channel(self) -> MavlinkCommandChannel:
        """PX4's commands (``tiltlink.px4.handshake``'s steps, e.g. LAND, run with ``run_step``) on this link."""
        return MavlinkCommandChannel(self.conn, lambda: self.setpoints_sent)

    # -- the autopilot's parameters -----------------------------------------------------------------------
    def parameters(self, tick: Tick | None) -> ParamClient | None:
        """PX4's parameters over PARAM_REQUEST_READ / PARAM_SET (None against a simulator: we are its autopilot)."""
        return None if self.simulator else ParamClient(self.conn, tick)

    # -- reporting -----------------------------------------------------------------------------------------
    def rates(self, min_count: int = 5) -> dict[str, float]:
        return self.transport.meter.rates(min_count)

    def rates_report(self, requested_hz: float) -> str:
        used = ("HIL_STATE_QUATERNION",) if self.simulator else ("ATTITUDE_QUATERNION", "LOCAL_POSITION_NED")
        wall = self.transport.meter.rates(min_count=2)
        got = ", ".join(f"{n} {wall.get(n, 0.0):g} Hz" for n in used)
        fr = self.telemetry.flight_rates()
        clock = self.telemetry.clock
        sync = ""
        if self.timesync:
            sync = (f"; TIMESYNC round trip {clock.rtt * 1e3:.1f} ms ({clock.answers} answers)" if clock.answers
                    else "; no TIMESYNC answer: staleness by arrival time only")  # fmt: skip
        return (
            f"telemetry (requested {requested_hz:g} Hz): {got} wall clock; attitude {fr['attitude']:g} Hz, "
            f"position {fr['position']:g} Hz of the peer's clock{sync}"
        )

    # -- recording -----------------------------------------------------------------------------------------
    def record_wire(self) -> None:
        if self.transport.tap is None:
            self.transport.tap = WireTap(RecordBuilder().record)

    def drain_records(self) -> list[WireEvent]:
        tap = self.transport.tap
        return tap.drain() if tap is not None else []

    @property
    def wire_dropped(self) -> int:
        tap = self.transport.tap
        return tap.dropped if tap is not None else 0


__all__ = ["DEFAULT_CONNECT", "MavlinkLink", "wire_record"]
