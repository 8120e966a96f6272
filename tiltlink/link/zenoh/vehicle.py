"""``ZenohLink``: the ``VehicleLink`` to PX4 over its Zenoh uORB bridge (PX4 main; experimental since v1.16).

Set points go as PX4's uORB set-point topics with ``offboard_control_mode`` saying which
(``tiltlink.link.uorb_setpoints``; ``motors`` with the collective thrust on ``vehicle_thrust_setpoint`` beside
``actuator_motors``, for PX4's land detector). Mode and arming go as
``vehicle_command`` (176, 400) answered on ``vehicle_command_ack``.

Samples arrive on Zenoh's threads: the callback only queues ``(topic, payload, attachment)``; ``poll`` decodes
them on the bridge's thread. All of PX4's topics come through one subscriber (``<domain>/fmu/out/**``, the topic
looked up by key), because zenoh-python runs each subscriber's callback on a thread of its own: with one
subscriber per topic, samples of different topics were queued in an order of their threads' making (about one
in ten odometry/attitude pairs swapped), so a lockstep cycle could run on a step's attitude with the previous
step's position, or twice for one step. The vehicle is the PX4 whose ``vehicle_status.system_id`` is ``target_system``:
its samples' publisher GID (the attachment's last 16 bytes) is locked at ``open``; samples from any other GID
are counted in ``ignored`` and dropped.
"""

from __future__ import annotations

import collections
import math
import struct
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from tiltlink.control.geometry import Geometry
from tiltlink.link.encoder import SetpointEncoder
from tiltlink.link.errors import HeartbeatTimeout, LinkError, PeerLost
from tiltlink.link.handshake_driver import OffboardStepsOverChannel
from tiltlink.link.rates import RateMeter
from tiltlink.link.state import TelemetryLimits
from tiltlink.link.uorb_commands import SOURCE_SYSTEM, CommandFields, UorbCommandChannel
from tiltlink.link.uorb_setpoints import OFFBOARD_CONTROL_MODE, UorbSetpoints, setpoint_topics
from tiltlink.link.uorb_telemetry import NAV_STATE_NAMES, UorbTelemetry
from tiltlink.link.vehicle import Commands, Tick
from tiltlink.link.wire_tap import TapRecording, WireTap
from tiltlink.link.zenoh.session import open_session, parse_locator
from tiltlink.px4.units import allocator_units
from tiltlink.wire.cdr import CDR_LE_HEADER, CdrError, Layout
from tiltlink.wire.record import WireRecord
from tiltlink.wire.uorb import values
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, Endpoint, parse_token, ros_type, token_key

_LAYOUTS: dict[str, Layout] = {name: t.layout for name, t in ZENOH_TOPICS.items()}
_OUT_TOPICS = tuple(t for t in ZENOH_TOPICS.values() if t.direction == "out")
_COMMAND = _LAYOUTS["/fmu/in/vehicle_command"]

REQUIRED_OUT = ("/fmu/out/vehicle_odometry", "/fmu/out/vehicle_status", "/fmu/out/vehicle_command_ack")
#: offboard_control_mode goes out with every set point up to this rate, then decimated to it [Hz] (PX4: > 2 Hz)
OCM_RATE = 50.0
_ATTACHMENT = struct.Struct("<qqB16s")


class ZenohLink(OffboardStepsOverChannel, TapRecording):
    """One PX4 over Zenoh. ``url``: ``zenoh:tcp/HOST:PORT``; ``domain``: ZENOH_DOMAIN_ID; ``embed_router``:
    run the router in this process when nothing answers at the locator."""

    simulator = False
    lockstep_clock = True  # every telemetry sample's timestamp_sample is the step time in a lockstep SITL
    telemetry_needed = (
        "The bridge needs /fmu/out/vehicle_odometry from PX4's Zenoh bridge (is PX4's zenoh module running with "
        "ZENOH_ENABLE=1 and connected to this router?)."
    )

    def __init__(
        self,
        output: str,
        geometry: Geometry,
        url: str,
        target_system: int = 1,
        domain: int = 0,
        max_rate: float = 30.0,
        max_age: float = 0.05,
        limits: TelemetryLimits | None = None,
        embed_router: bool = True,
        control_rate: float = 250.0,
        lockstep: bool = False,
        config_file: str | None = None,
        thrust_hint: bool = True,
    ) -> None:
        setpoint_topics(output)  # ValueError for an unknown output mode
        self.output = output
        self.url = url
        self.locator = parse_locator(url)
        self.domain = int(domain)
        self.target_system = int(target_system)
        self.embed_router = embed_router
        self.config_file = config_file  # --zenoh-config: the session's base config (TLS, access control)
        # lockstep: a dropped set point is a step the SITL never simulates, so set points block instead (real time:
        # Zenoh's default, drop, so that a congested link never stalls the control loop)
        self.congestion = zenoh.CongestionControl.BLOCK if lockstep else zenoh.CongestionControl.DROP
        self.encoder = SetpointEncoder(output, geometry, max_rate, torque_units=allocator_units(geometry))
        self.waiting_for = f"PX4's topics and a vehicle_status from system {target_system}"
        self.setpoints = UorbSetpoints(output, _LAYOUTS, geometry.thrust_model_factor, thrust_hint)
        self.telemetry = UorbTelemetry(max_age=max_age, limits=limits)
        self.meter = RateMeter()
        self.ignored = 0
        self.bad = 0  # payloads that did not decode
        self.tap: WireTap | None = None  # recording: every accepted and sent sample, undecoded
        self.session: zenoh.Session | None = None
        self.router = False
        self.endpoints: dict[str, Endpoint] = {}
        self.gid: bytes | None = None  # the locked vehicle's publisher GID
        self.ocm_every = max(1, math.ceil(control_rate / OCM_RATE))
        self._queue: collections.deque[tuple[str, bytes, bytes]] = collections.deque()
        self._event = threading.Event()
        self._subs: list[Any] = []
        self._pubs: dict[str, Any] = {}
        self._token_sub: Any = None
        self.sent = 0  # samples put (also the attachment's sequence number)
        self._sent = 0
        self._last_alive = 0.0
        self._texts: list[tuple[str, str]] = []
        self._failsafe_said = False
        self._codecs = {t.name: t.layout for t in _OUT_TOPICS}
        self._gid_out = bytes((0x74, 0x6C, SOURCE_SYSTEM)) + bytes(13)  # ours, in our attachments

    # -- connection ----------------------------------------------------------------------------------------
    def open(self, timeout: float) -> str:
        """Open the session (or the embedded router), subscribe PX4's topics, wait for its tokens and for a
        ``vehicle_status`` of ``target_system``; then lock onto that vehicle."""
        opened = open_session(self.locator, self.embed_router, self.config_file)
        self.session, self.router = opened.session, opened.router
        s = self.session
        self._token_sub = s.liveliness().declare_subscriber(token_key(self.domain), self._on_token, history=True)
        self._subs.append(s.declare_subscriber(f"{self.domain}/fmu/out/**", self._sample_handler()))
        deadline = time.monotonic() + timeout
        needed = (*REQUIRED_OUT, "/fmu/in/offboard_control_mode", "/fmu/in/vehicle_command",
                  *self.setpoints.topics)  # fmt: skip
        where = f"{self.url} (domain {self.domain}{', tiltlink is the router' if self.router else ''})"
        while True:
            self.poll(0.01)
            st = self.telemetry.status
            missing = [t for t in needed if t not in self.endpoints]
            if not missing and st.system_id == self.target_system and self.gid is not None:
                break
            if time.monotonic() >= deadline:
                self.close()
                if not self.endpoints:
                    raise HeartbeatTimeout(
                        f"no PX4 on {where} within {timeout:g} s: no liveliness token of any PX4 topic. Is PX4 "
                        "running with ZENOH_ENABLE=1 and its zenoh module pointed at this locator?"
                    )
                if missing:
                    raise LinkError(
                        f"PX4 on {where} does not offer {', '.join(missing)}: add them to its Zenoh topics "
                        "(PX4 shell: zenoh config add publisher|subscriber TOPIC TYPE; then zenoh stop; zenoh start)"
                    )
                others = f" (vehicle_status came from system {st.system_id}: check --target-system)" if st.t > 0 else ""
                raise HeartbeatTimeout(f"no vehicle_status from system {self.target_system} on {where}{others}")
        for topic in ("/fmu/in/offboard_control_mode", "/fmu/in/vehicle_command", *self.setpoints.topics):
            self._pubs[topic] = s.declare_publisher(self.endpoints[topic].key, congestion_control=self.congestion)
        zid = self.endpoints["/fmu/out/vehicle_status"].zid
        return f"vehicle_status from system {self.target_system} (PX4 zid {zid}) on {where}"

    def close(self) -> None:
        for sub in self._subs:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subs.clear()
        self._pubs.clear()
        if self._token_sub is not None:
            try:
                self._token_sub.undeclare()
            except zenoh.ZError:
                pass
            self._token_sub = None
        if self.session is not None:
            try:
                self.session.close()
            except zenoh.ZError:
                pass
            self.session = None

    def request_telemetry(self, rate_hz: float, tick: Tick) -> list[str]:
        if "/fmu/out/vehicle_angular_velocity" not in self.endpoints:
            return [
                "PX4 does not publish vehicle_angular_velocity: body rates come from vehicle_odometry "
                f"({self.meter.rate('/fmu/out/vehicle_odometry'):.0f} Hz); see the README to add it"
            ]
        return []

    # -- receiving (Zenoh threads: queue only) ----------------------------------------------------------------
    def _on_token(self, sample: zenoh.Sample) -> None:
        if sample.kind != zenoh.SampleKind.PUT:
            return
        ep = parse_token(str(sample.key_expr))
        if ep is not None and ep.domain == self.domain:
            self.endpoints.setdefault(ep.topic, ep)

    def _sample_handler(self) -> Callable[[zenoh.Sample], None]:
        """The one callback of every PX4 topic: the topic by the key's ``<domain>/fmu/out/<name>/<type>`` head
        (any other key, e.g. a topic under another message type, is dropped)."""
        queue, event = self._queue, self._event
        by_head = {f"{self.domain}/{t.name.lstrip('/')}/{ros_type(t.type_name)}": t.name for t in _OUT_TOPICS}

        def on_sample(sample: zenoh.Sample) -> None:
            topic = by_head.get("/".join(str(sample.key_expr).split("/", 5)[:5]))
            if topic is None:
                return
            att = sample.attachment
            queue.append((topic, sample.payload.to_bytes(), att.to_bytes() if att is not None else b""))
            event.set()

        return on_sample

    def feed(self, topic: str, payload: bytes, attachment: bytes = b"") -> None:
        """Queue one sample as if it had arrived on ``topic`` (what the subscribers do; for tests and tools)."""
        self._queue.append((topic, payload, attachment))
        self._event.set()

    def poll(self, timeout: float) -> int:
        q = self._queue
        if not q:
            if timeout <= 0.0:
                return 0
            self._event.wait(timeout)
        self._event.clear()
        n = 0
        now = time.monotonic()
        tel = self.telemetry
        tap = self.tap
        while q:
            topic, payload, att = q.popleft()
            gid = att[17:33] if len(att) >= 33 else None
            if gid is not None:
                if self.gid is None:
                    if topic != "/fmu/out/vehicle_status":
                        continue  # not locked yet: only vehicle_status says which PX4 is ours
                elif gid != self.gid:
                    self.ignored += 1  # another PX4 on the domain
                    continue
            try:
                if payload[:2] != CDR_LE_HEADER[:2]:
                    raise CdrError(f"{topic}: encapsulation {payload[:2].hex()} is not CDR little endian (0001)")
                ours = tel.take(topic, self._codecs[topic], payload, now, self.target_system, offset=4)
            except CdrError:
                self.bad += 1
                continue
            if topic == "/fmu/out/vehicle_status":
                if not ours:
                    self.ignored += 1  # another vehicle on the same domain
                    continue
                if self.gid is None and gid is not None:
                    self.gid = gid
                self._watch_failsafe()
            self._last_alive = now
            self.meter.add(topic, now)
            if tap is not None:
                tap.add("in", (topic, payload))
            n += 1
        return n

    def _watch_failsafe(self) -> None:
        st = self.telemetry.status
        if st.failsafe and not self._failsafe_said:
            self._texts.append(("WARN", f"PX4 reports a failsafe ({self.mode})"))
        self._failsafe_said = st.failsafe

    def check_alive(self, now: float, timeout: float) -> None:
        if self._last_alive and now - self._last_alive > timeout:
            raise PeerLost(
                f"no message from PX4 (system {self.target_system}) on {self.url} for "
                f"{now - self._last_alive:.1f} s (limit {timeout:g} s): PX4 or the router went away"
            )

    def mark_alive(self, now: float) -> None:
        self._last_alive = now

    @property
    def armed(self) -> bool:
        return self.telemetry.status.arming_state == values.ARMING_STATE_ARMED

    @property
    def offboard(self) -> bool:
        return self.telemetry.status.nav_state == values.NAV_STATE_OFFBOARD

    @property
    def status_count(self) -> int:
        return self.telemetry.n_status

    @property
    def airborne(self) -> bool | None:
        landed = self.telemetry.landed  # vehicle_land_detected
        return None if landed is None else not landed

    @property
    def mode(self) -> str:
        st = self.telemetry.status
        name = NAV_STATE_NAMES.get(st.nav_state, "?")
        return f"nav_state {st.nav_state} {name}" + (", failsafe" if st.failsafe else "")

    def status_texts(self) -> Sequence[tuple[str, str]]:
        if not self._texts:
            return ()
        out, self._texts = self._texts, []
        return out

    # -- sending -------------------------------------------------------------------------------------------
    def _put(self, topic: str, payload: bytes, time_usec: int) -> None:
        self.sent += 1
        att = _ATTACHMENT.pack(self.sent, time_usec, 16, self._gid_out)
        try:
            self._pubs[topic].put(payload, attachment=att)
        except zenoh.ZError as exc:
            raise PeerLost(f"{self.url}: cannot publish {topic}: {exc}") from None
        if self.tap is not None:
            self.tap.add("out", (topic, payload))

    def send_setpoint(self, commands: Commands, time_usec: int, armed: bool) -> None:
        if self._sent % self.ocm_every == 0:
            self._put(OFFBOARD_CONTROL_MODE, CDR_LE_HEADER + self.setpoints.offboard_control_mode(time_usec), time_usec)
        self._sent += 1
        for topic, body in self.setpoints.samples(commands, time_usec):
            self._put(topic, CDR_LE_HEADER + body, time_usec)

    def keepalive(self) -> None:
        """Nothing to send: PX4 sees us through the set-point stream (offboard_control_mode)."""

    # -- handshake (tiltlink.px4.handshake over tiltlink.link.uorb_commands) --------------------------------
    def command_channel(self) -> UorbCommandChannel:
        """PX4's commands (``tiltlink.px4.handshake``'s steps, run with ``run_step``) on this link."""
        peer = f"system {self.target_system} on {self.url}"
        return UorbCommandChannel(
            self._publish_command, self.telemetry, self.target_system, peer, lambda: self._sent, lambda: self.mode
        )

    def _publish_command(self, fields: CommandFields) -> None:
        """Publish one ``vehicle_command`` (its answer arrives in ``telemetry.acks``)."""
        self._put("/fmu/in/vehicle_command", _COMMAND.pack(*fields), 0)

    # -- parameters: PX4's Zenoh bridge has no parameter service ------------------------------------------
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
        return (
            f"telemetry (PX4's own rates over Zenoh; {requested_hz:g} Hz control): {got} wall clock; attitude "
            f"{fr['attitude']:g} Hz, position {fr['position']:g} Hz of PX4's clock"
        )

    # -- recording -----------------------------------------------------------------------------------------
    def wire_record(self, item: object) -> WireRecord:
        """The log record of a ``(topic, payload)`` sample: the CDR bytes and the uORB fields (none when they
        do not decode)."""
        topic, payload = item  # type: ignore[misc]
        m = _LAYOUTS.get(topic)
        fields: dict[str, Any] = {}
        if m is not None:
            try:
                fields = m.decode(payload)
            except CdrError:
                fields = {}
        return WireRecord("zenoh", 0, topic, self.target_system, 0, bytes(payload), fields)


__all__ = ["OCM_RATE", "ZenohLink"]
