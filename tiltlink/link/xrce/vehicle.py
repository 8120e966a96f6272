"""``XrceLink``: the ``VehicleLink`` to PX4 over its uXRCE-DDS bridge (every PX4 since v1.14): tiltlink is the agent.

PX4's ``uxrce_dds_client`` pings the agent's UDP port, connects, creates its participant and one DDS entity per
bridged uORB topic, and then publishes telemetry (WRITE_DATA) and reads what the agent sends to its readers
(DATA). ``AgentSession`` (``tiltlink.link.xrce.session``) answers all of that as eProsima's agent would; no DDS
sits behind it, none is needed: PX4 only reads the agent's status codes. This module is the shell around it: one
UDP socket bound to ``--connect`` (``tiltlink.link.xrce.endpoint``), the session's events turned into telemetry
(``tiltlink.link.uorb_telemetry``, the same decoding as the Zenoh link's), set points packed as on Zenoh
(``tiltlink.link.uorb_setpoints``, bodies without the encapsulation header, ``timestamp`` 0 so that PX4 stamps
them on arrival) and the handshake over ``vehicle_command`` / ``vehicle_command_ack`` / ``vehicle_status``
(``UorbCommandChannel``; PX4's vehicle_command service, v1.15+, is not used: the topic works on every version).

Topics are found by name in PX4's CREATEs and their layouts picked by what PX4 announces
(``tiltlink.link.xrce.topics``), once per session at its first sample. Time sync is answered with PX4's own clock
(``AgentSession.echo_client_clock``), so telemetry keeps PX4's timestamps as on the other links. PX4 is alive while
datagrams come from its session (samples, pings); a DELETE of its session or silence for ``peer_timeout`` is a
lost peer. After an agent restart PX4 re-creates its session (pings, CREATE_CLIENT, entities): the link takes the
new session, so ``--reconnect`` resumes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Hashable, Sequence
from typing import Any

from tiltlink.control.geometry import Geometry
from tiltlink.link.arrival import poll_until, sleep_and_drain
from tiltlink.link.encoder import SetpointEncoder
from tiltlink.link.errors import HeartbeatTimeout, LinkError, PeerLost
from tiltlink.link.handshake_driver import OffboardStepsOverChannel
from tiltlink.link.rates import RateMeter
from tiltlink.link.state import TelemetryLimits
from tiltlink.link.uorb_commands import CommandFields, UorbCommandChannel
from tiltlink.link.uorb_setpoints import INPUT_TOPICS, OFFBOARD_CONTROL_MODE, UorbSetpoints, setpoint_topics
from tiltlink.link.uorb_telemetry import NAV_STATE_NAMES, UorbTelemetry, UorbVehicleStatus
from tiltlink.link.vehicle import Commands, Tick
from tiltlink.link.wire_tap import TapRecording, WireTap
from tiltlink.link.xrce.agent import Agent
from tiltlink.px4.units import allocator_units
from tiltlink.wire.cdr import CdrError, Layout
from tiltlink.wire.record import WireRecord
from tiltlink.wire.uorb.topics import TELEMETRY_TOPICS

COMMAND = "/fmu/in/vehicle_command"
REQUIRED_OUT = ("/fmu/out/vehicle_odometry", "/fmu/out/vehicle_status", "/fmu/out/vehicle_command_ack")
#: offboard_control_mode goes out with every set point up to this rate, then decimated to it [Hz] (PX4: > 2 Hz)
OCM_RATE = 50.0
_NEEDED = (*(t.name for t in TELEMETRY_TOPICS), *INPUT_TOPICS, COMMAND)


class XrceLink(OffboardStepsOverChannel, TapRecording, UorbVehicleStatus):
    """One PX4 over uXRCE-DDS. ``url``: ``xrce:udp:HOST:PORT``; ``px4_version``: the layouts of that PX4
    version instead of the ones its topic names imply; ``thrust_hint``: ``motors`` also sends
    vehicle_thrust_setpoint (without it PX4's land detector sees zero throttle)."""

    simulator = False
    connect_note = ""  # said after the open line (a serial port's bandwidth budget, set by the factory)
    lockstep_clock = True  # every telemetry sample's timestamp_sample is the step time in a lockstep SITL
    telemetry_needed = (
        "The bridge needs fmu/out/vehicle_odometry from PX4's uXRCE-DDS client (is uxrce_dds_client running and "
        "pointed at this agent: UXRCE_DDS_AG_IP / UXRCE_DDS_PRT, SITL: PX4_UXRCE_DDS_PORT?)."
    )

    def __init__(
        self,
        output: str,
        geometry: Geometry,
        url: str,
        target_system: int = 1,
        max_rate: float = 30.0,
        max_age: float = 0.05,
        max_position_age: float = 0.1,
        limits: TelemetryLimits | None = None,
        control_rate: float = 250.0,
        px4_version: str | None = None,
        thrust_hint: bool = True,
    ) -> None:
        self.setpoint_topics = setpoint_topics(output, thrust_hint)  # ValueError for an unknown output mode
        self.agent = Agent(url, _NEEDED, px4_version)
        self.output = output
        self.url = url
        self.target_system = int(target_system)
        self.thrust_model_factor = float(geometry.thrust_model_factor)
        self.thrust_hint = thrust_hint
        self.encoder = SetpointEncoder(output, geometry, max_rate, torque_units=allocator_units(geometry))
        self.waiting_for = f"PX4's uXRCE-DDS client and a vehicle_status from system {target_system}"
        self.telemetry = UorbTelemetry(max_age=max_age, limits=limits, max_position_age=max_position_age)
        self.meter = RateMeter()
        self.setpoints: UorbSetpoints | None = None  # packed with the layouts of the session's PX4 version
        self._setpoints_for: object = None  # the agent's Resolved they were made for
        self.other_systems = 0  # vehicle_status of another system id
        self.bad = 0  # sample bodies that did not decode (shorter than the layout)
        self.tap: WireTap | None = None
        self.ocm_every = max(1, math.ceil(control_rate / OCM_RATE))
        self._sent = 0
        self._texts: list[tuple[str, str]] = []
        self._failsafe_said = False

    @property
    def ignored(self) -> int:
        """Datagrams from a second client and vehicle_status of other systems, dropped."""
        return self.agent.ignored + self.other_systems

    # -- connection ----------------------------------------------------------------------------------------
    def open(self, timeout: float) -> str:
        """Bind the agent's port, wait for PX4's session, its topics and a ``vehicle_status`` of
        ``target_system``. Raises LinkError (port taken, topics missing or of unknown layouts), HeartbeatTimeout."""
        agent = self.agent
        agent.bind()
        deadline = time.monotonic() + timeout
        needed_in = (OFFBOARD_CONTROL_MODE, COMMAND, *self.setpoint_topics)
        while True:
            self.poll(0.01)
            if agent.error is not None:
                self.close()
                raise LinkError(agent.error)
            st = self.telemetry.status
            missing = agent.missing(REQUIRED_OUT, needed_in)
            if agent.resolved is not None and not missing and st.system_id == self.target_system:
                break
            if time.monotonic() >= deadline:
                self.close()
                raise self._open_failure(timeout, missing)
        assert agent.resolved is not None
        ns = agent.topics.namespace or "none"
        return (
            f"vehicle_status from system {self.target_system} over uXRCE-DDS on {self.url} (PX4's client at "
            f"{_address(agent.peer)}, {agent.resolved.describe()}, namespace {ns}){self.connect_note}"
        )

    def _open_failure(self, timeout: float, missing: list[str]) -> LinkError:
        where = f"{self.url} within {timeout:g} s"
        agent = self.agent
        if not agent.datagrams_in:
            return HeartbeatTimeout(
                f"no PX4 client on {where}: nothing arrived. Is PX4's uxrce_dds_client running and pointed at this "
                "address (UXRCE_DDS_AG_IP / UXRCE_DDS_PRT; SITL: PX4_UXRCE_DDS_PORT)?"
            )
        if not agent.session.connected:
            return HeartbeatTimeout(f"PX4's client pinged {where} but created no session")
        if agent.resolved is None:
            return HeartbeatTimeout(f"PX4's session on {where} published no sample (still creating its topics?)")
        if missing:
            return LinkError(
                f"PX4 on {self.url} does not bridge {', '.join(missing)}: add them to its uXRCE-DDS topics "
                "(src/modules/uxrce_dds_client/dds_topics.yaml) and rebuild"
            )
        st = self.telemetry.status
        others = f" (vehicle_status came from system {st.system_id}: check --target-system)" if st.t > 0 else ""
        return HeartbeatTimeout(f"no vehicle_status from system {self.target_system} on {where}{others}")

    def close(self) -> None:
        self.agent.close()

    def request_telemetry(self, rate_hz: float, tick: Tick) -> list[str]:
        if "/fmu/out/vehicle_angular_velocity" not in self.agent.topics.dds:
            return [
                "PX4 does not bridge vehicle_angular_velocity over uXRCE-DDS (not in its default topics): body "
                "rates come from vehicle_odometry"
            ]
        return []

    # -- receiving -------------------------------------------------------------------------------------------
    def poll(self, timeout: float) -> int:
        return self.take_samples(self.agent.receive(timeout))

    def take_until(self, end: float) -> int:
        """UDP: sleep to ``end``, then drain, each sample with the kernel's receive time of its datagram; serial
        (no time per datagram): each read as it arrives."""
        agent = self.agent
        if not agent.rx_stamped:
            return poll_until(self.poll, end)

        def drain() -> int:
            arrivals: list[float] = []
            return self.take_samples(agent.drain(arrivals), arrivals)

        return sleep_and_drain(drain, end)

    def take_samples(self, samples: Sequence[tuple[str, Layout, bytes]], arrivals: Sequence[float] = ()) -> int:
        """Decode PX4's samples (``Agent.receive`` / ``Agent.handle``) into the telemetry, each arrived at
        ``arrivals[i]`` (none: now); returns those accepted."""
        now = time.monotonic()
        tel, tap, n = self.telemetry, self.tap, 0
        for i, (topic, layout, body) in enumerate(samples):
            if arrivals:
                now = arrivals[i]
            try:
                ours = tel.take(topic, layout, body, now, self.target_system)
            except CdrError:
                self.bad += 1  # a body shorter than the layout: refused, never read past its end
                continue
            if topic == "/fmu/out/vehicle_status":
                if not ours:
                    self.other_systems += 1
                    continue
                self._watch_failsafe()
            self.meter.add(topic, now)
            if tap is not None:
                tap.add("in", (topic, body))
            n += 1
        return n

    def _watch_failsafe(self) -> None:
        st = self.telemetry.status
        if st.failsafe and not self._failsafe_said:
            self._texts.append(("WARN", f"PX4 reports a failsafe ({self.mode})"))
        self._failsafe_said = st.failsafe

    def check_alive(self, now: float, timeout: float) -> None:
        agent = self.agent
        if agent.error is not None:
            raise LinkError(agent.error)
        if agent.last_alive and now - agent.last_alive > timeout:
            raise PeerLost(
                f"nothing from PX4's uXRCE-DDS session (system {self.target_system}) on {self.url} for "
                f"{now - agent.last_alive:.1f} s (limit {timeout:g} s): PX4 went away or deleted its session"
            )

    def mark_alive(self, now: float) -> None:
        self.agent.last_alive = now

    @property
    def mode(self) -> str:
        st = self.telemetry.status
        name = NAV_STATE_NAMES.get(st.nav_state, "?")
        return f"nav_state {st.nav_state} {name}" + (", failsafe" if st.failsafe else "")

    def status_texts(self) -> Sequence[tuple[str, str]]:
        texts = self.agent.texts
        if not self._texts and not texts:
            return ()
        out, self._texts = [*texts, *self._texts], []
        texts.clear()
        return out

    # -- sending -------------------------------------------------------------------------------------------
    def _publish(self, topic: str, body: bytes) -> None:
        if self.agent.publish(topic, body) and self.tap is not None:
            self.tap.add("out", (topic, body))

    def _current_setpoints(self) -> UorbSetpoints | None:
        """The set-point packer for the layouts of the PX4 version talked to (None before PX4's first sample)."""
        resolved = self.agent.resolved
        if resolved is not None and resolved is not self._setpoints_for:
            self.setpoints = UorbSetpoints(
                self.output, resolved.layouts, self.thrust_model_factor, self.thrust_hint, stamp=False
            )
            self._setpoints_for = resolved
        return self.setpoints

    def send_setpoint(self, commands: Commands, time_usec: int, armed: bool) -> None:
        sp = self._current_setpoints()
        if sp is None:
            self.agent.unsent += 1
            return
        if self._sent % self.ocm_every == 0:
            self._publish(OFFBOARD_CONTROL_MODE, sp.offboard_control_mode(time_usec))
        self._sent += 1
        for topic, body in sp.samples(commands, time_usec):
            self._publish(topic, body)

    def keepalive(self) -> None:
        """Nothing to send: PX4 sees the agent through the DATA stream and its ping answers."""

    # -- handshake (tiltlink.px4.handshake over tiltlink.link.uorb_commands) --------------------------------
    def command_channel(self) -> UorbCommandChannel:
        """PX4's commands on this link (``vehicle_command`` out, ``vehicle_command_ack`` and status in)."""
        peer = f"system {self.target_system} on {self.url}"
        return UorbCommandChannel(
            self._publish_command, self.telemetry, self.target_system, peer, lambda: self._sent, lambda: self.mode
        )

    def _publish_command(self, fields: CommandFields) -> None:
        resolved = self.agent.resolved
        layout = resolved.layouts.get(COMMAND) if resolved is not None else None
        if layout is None:
            self.agent.unsent += 1
            return
        self._publish(COMMAND, layout.pack_body(*fields))

    # -- parameters: PX4's uXRCE-DDS bridge has no parameter service --------------------------------------
    def parameters(self, tick: Tick | None) -> None:
        return None

    # -- reporting -----------------------------------------------------------------------------------------
    def rates(self, min_count: int = 5) -> dict[str, float]:
        return self.meter.rates(min_count)

    def rates_report(self, requested_hz: float) -> str:
        wall = self.meter.rates(min_count=2)
        used = [t for t in ("/fmu/out/vehicle_odometry", "/fmu/out/vehicle_attitude") if t in wall]
        got = ", ".join(f"{t.rsplit('/', 1)[1]} {wall[t]:g} Hz" for t in used) or "nothing"
        fr = self.telemetry.flight_rates()
        a = self.agent
        return (
            f"telemetry (PX4's own rates over uXRCE-DDS; {requested_hz:g} Hz control): {got} wall clock; attitude "
            f"{fr['attitude']:g} Hz, position {fr['position']:g} Hz of PX4's clock; datagrams in {a.datagrams_in}, "
            f"out {a.datagrams_out}, bad {a.bad + self.bad}"
        )

    # -- recording -----------------------------------------------------------------------------------------
    def wire_record(self, item: object) -> WireRecord:
        """The log record of a ``(topic, body)`` sample: the CDR body and the uORB fields (none when they do not
        decode)."""
        topic, body = item  # type: ignore[misc]
        resolved = self.agent.resolved
        layout = resolved.layouts.get(topic) if resolved is not None else None
        fields: dict[str, Any] = {}
        if layout is not None:
            try:
                fields = layout.decode_body(body)
            except CdrError:
                fields = {}
        return WireRecord("xrce", 0, topic, self.target_system, 0, bytes(body), fields)


def _address(addr: Hashable | None) -> str:
    if isinstance(addr, tuple) and len(addr) == 2:
        return f"{addr[0]}:{addr[1]}"
    return str(addr)


__all__ = ["OCM_RATE", "REQUIRED_OUT", "XrceLink"]
