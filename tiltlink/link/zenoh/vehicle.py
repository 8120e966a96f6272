"""``ZenohLink``: the ``VehicleLink`` to PX4 over its Zenoh uORB bridge (PX4 main; experimental since v1.16).

Set points go as PX4's uORB set-point topics with ``offboard_control_mode`` saying which
(``tiltlink.link.uorb_setpoints``; ``motors`` with the collective thrust on ``vehicle_thrust_setpoint`` beside
``actuator_motors``, for PX4's land detector). Mode and arming go as
``vehicle_command`` (176, 400) answered on ``vehicle_command_ack``.

Samples arrive on Zenoh's threads and are queued with their arrival time (``tiltlink.link.zenoh.inbox``);
``poll`` decodes them on the bridge's thread. They come through one subscriber (``<domain>/fmu/out/vehicle_$*/**``)
so that they are queued in PX4's order (one per topic swapped about one in ten odometry/attitude pairs: a
lockstep cycle on a step's attitude with the previous position, or two for one step). The vehicle is the PX4
whose ``vehicle_status.system_id`` is ``target_system``: its samples' publisher GID (the attachment's last 16
bytes) is locked at ``open``; samples from any other GID are counted in ``ignored`` and dropped.

The state comes from whichever of PX4's pose topics send (``tiltlink.link.uorb_sources``; PX4 main may declare
vehicle_odometry and never send it): ``open`` waits up to ``SOURCE_WAIT_S`` for each, says the sources, and
``request_telemetry`` names the silent ones (``status_texts`` both, when only the flight's samples tell).
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Sequence
from typing import Any

import zenoh

from tiltlink.control.geometry import Geometry
from tiltlink.link.arrival import sleep_and_drain
from tiltlink.link.encoder import SetpointEncoder
from tiltlink.link.errors import HeartbeatTimeout, LinkError, PeerLost
from tiltlink.link.handshake_driver import OffboardStepsOverChannel
from tiltlink.link.offboard_stall import OffboardStallWatch
from tiltlink.link.rates import RateMeter
from tiltlink.link.setpoint_pacing import SPACING, NewestOnly
from tiltlink.link.state import TelemetryLimits
from tiltlink.link.uorb_commands import SOURCE_SYSTEM, CommandFields, UorbCommandChannel
from tiltlink.link.uorb_setpoints import OFFBOARD_CONTROL_MODE, UorbSetpoints, setpoint_topics
from tiltlink.link.uorb_sources import (
    ANGULAR_VELOCITY,
    ATTITUDE,
    LOCAL_POSITION,
    ODOMETRY,
    POSE_TOPICS,
    SOURCE_WAIT_S,
    SourceWatch,
    choose_sources,
)
from tiltlink.link.uorb_telemetry import NAV_STATE_NAMES, UorbTelemetry, UorbVehicleStatus
from tiltlink.link.vehicle import Commands, Tick
from tiltlink.link.wire_tap import TapRecording, WireTap
from tiltlink.link.zenoh.inbox import Sample, SampleInbox
from tiltlink.link.zenoh.session import SETPOINT_QOS, open_session, parse_locator
from tiltlink.px4.units import allocator_units
from tiltlink.wire.cdr import CDR_LE_HEADER, CdrError, Layout
from tiltlink.wire.record import WireRecord
from tiltlink.wire.uorb.topics import TELEMETRY_TOPICS
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, Endpoint, token_key

_LAYOUTS: dict[str, Layout] = {name: t.layout for name, t in ZENOH_TOPICS.items()}
_OUT_TOPICS = tuple(ZENOH_TOPICS[t.name] for t in TELEMETRY_TOPICS)  # what UorbTelemetry reads: subscribed
#: the one subscription's key below ``<domain>/``: every topic UorbTelemetry reads is a ``vehicle_*`` one, so PX4's
#: other topics (sensor_combined at 244 Hz, battery_status at 97 Hz ...) never reach the callback
SUBSCRIPTION = "fmu/out/vehicle_$*/**"
_COMMAND = _LAYOUTS["/fmu/in/vehicle_command"]

REQUIRED_OUT = ("/fmu/out/vehicle_status", "/fmu/out/vehicle_command_ack")
#: one of each group must be offered: the attitude and the position source (rates can be differenced)
REQUIRED_ONE_OF = ((ATTITUDE, ODOMETRY), (LOCAL_POSITION, ODOMETRY))

#: offboard_control_mode goes out with every set point up to this rate, then decimated to it [Hz] (PX4: > 2 Hz)
OCM_RATE = 50.0
QUIET_S = 0.25  # [s] no pose sample for this long while waiting for the sources: the vehicle waits for us
_ATTACHMENT = struct.Struct("<qqB16s")


class ZenohLink(OffboardStepsOverChannel, TapRecording, UorbVehicleStatus):
    """One PX4 over Zenoh. ``url``: ``zenoh:tcp/HOST:PORT``; ``domain``: ZENOH_DOMAIN_ID; ``embed_router``:
    run the router in this process when nothing answers at the locator."""

    simulator = False
    lockstep_clock = True  # every telemetry sample's timestamp_sample is the step time in a lockstep SITL
    telemetry_needed = (
        "The bridge needs /fmu/out/vehicle_attitude or vehicle_odometry, and vehicle_local_position or "
        "vehicle_odometry, from PX4's Zenoh bridge (is PX4's zenoh module running with ZENOH_ENABLE=1 and "
        "connected to this router?)."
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
        max_position_age: float = 0.1,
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
        # set points block, boundedly (SETPOINT_QOS), and go one per SPACING control periods, the newest of any that
        # come closer (lockstep: every one, each is a simulator step); PX4 in failsafe while we send: a stalled path
        self.pacer: NewestOnly[tuple[Commands, int]] = NewestOnly(0.0 if lockstep else SPACING / control_rate)
        self.stall = OffboardStallWatch()
        self.encoder = SetpointEncoder(output, geometry, max_rate, torque_units=allocator_units(geometry))
        self.waiting_for = f"PX4's topics and a vehicle_status from system {target_system}"
        self.setpoints = UorbSetpoints(output, _LAYOUTS, geometry.thrust_model_factor, thrust_hint)
        self.telemetry = UorbTelemetry(max_age=max_age, limits=limits, max_position_age=max_position_age)
        self.meter = RateMeter()
        self.ignored = 0
        self.bad = 0  # payloads that did not decode
        self.tap: WireTap | None = None  # recording: every accepted and sent sample, undecoded
        self.session: zenoh.Session | None = None
        self.router = False
        self.inbox = SampleInbox(self.domain, ((t.name, t.type_name) for t in _OUT_TOPICS))
        self.endpoints: dict[str, Endpoint] = self.inbox.endpoints  # PX4's topics, by liveliness token
        self.gid: bytes | None = None  # the locked vehicle's publisher GID
        self.ocm_every = max(1, math.ceil(control_rate / OCM_RATE))
        self._subs: list[Any] = []
        self._pubs: dict[str, Any] = {}
        self._token_sub: Any = None
        self.sent = 0  # samples put (also the attachment's sequence number)
        self._sent = 0
        self._last_alive, self._failsafe_said = 0.0, False
        self._texts: list[tuple[str, str]] = []
        self._codecs = {t.name: t.layout for t in _OUT_TOPICS}
        self._gid_out = bytes((0x74, 0x6C, SOURCE_SYSTEM)) + bytes(13)  # ours, in our attachments
        self.watch = SourceWatch((), False)  # the sources of the state (judged at open, or once samples tell)

    # -- connection ----------------------------------------------------------------------------------------
    def open(self, timeout: float) -> str:
        """Open the session (or the embedded router), subscribe PX4's topics, wait for its tokens and for a
        ``vehicle_status`` of ``target_system``; then lock onto that vehicle."""
        opened = open_session(self.locator, self.embed_router, self.config_file)
        self.session, self.router = opened.session, opened.router
        s, inbox = self.session, self.inbox
        self._token_sub = s.liveliness().declare_subscriber(token_key(self.domain), inbox.on_token, history=True)
        self._subs.append(s.declare_subscriber(f"{self.domain}/{SUBSCRIPTION}", inbox.sample_handler()))
        deadline = time.monotonic() + timeout
        needed = (*REQUIRED_OUT, "/fmu/in/offboard_control_mode", "/fmu/in/vehicle_command",
                  *self.setpoints.topics)  # fmt: skip
        where = f"{self.url} (domain {self.domain}{', tiltlink is the router' if self.router else ''})"
        while True:
            self.poll(0.01)
            st = self.telemetry.status
            missing = [t for t in needed if t not in self.endpoints] + [
                " or ".join(group) for group in REQUIRED_ONE_OF if not any(t in self.endpoints for t in group)
            ]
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
            self._pubs[topic] = s.declare_publisher(self.endpoints[topic].key, **SETPOINT_QOS)
        zid = self.endpoints["/fmu/out/vehicle_status"].zid
        said = self._await_sources(max(0.0, min(SOURCE_WAIT_S, deadline - time.monotonic())))
        return f"vehicle_status from system {self.target_system} (PX4 zid {zid}) on {where}; {said}"

    def _await_sources(self, wait: float) -> str:
        """Poll up to ``wait`` [s] until every offered pose topic has sent, then judge the sources. Returns what
        to say: the sources, or that they are not known yet (a lockstep vehicle sends only once streamed to;
        ``status_texts`` says them when they are)."""
        watch = self.watch = SourceWatch(self.endpoints, ANGULAR_VELOCITY in self.endpoints)
        counts = self.meter.counts  # since the lock: before it only vehicle_status is taken
        now = last = time.monotonic()
        end, seen = now + wait, 0
        # until all sent, the wait is over, or no pose sample for QUIET_S (a lockstep clock waiting for us)
        while any(t not in counts for t in watch.offered) and now < end and now - last < QUIET_S:
            self.poll(0.01)
            now, n = time.monotonic(), sum(counts.get(t, 0) for t in watch.offered)
            if n > seen:
                last, seen = now, n
        if not watch.judge(counts) or watch.sources is None:
            return "telemetry sources not known yet (too few pose samples so far)"
        return f"telemetry sources: {watch.sources.line()}"

    def close(self) -> None:
        for sub in [*self._subs, self._token_sub] if self._token_sub is not None else self._subs:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subs.clear()
        self._pubs.clear()
        self._token_sub = None
        if self.session is not None:
            try:
                self.session.close()
            except zenoh.ZError:
                pass
            self.session = None

    def request_telemetry(self, rate_hz: float, tick: Tick) -> list[str]:
        """Nothing to request (PX4 sends at its own rates); the warnings about the sources ``open`` found."""
        return self.watch.warnings(self.meter.rate(ODOMETRY))

    # -- receiving (Zenoh's threads queue: ``inbox``) ---------------------------------------------------------
    def feed(self, topic: str, payload: bytes, attachment: bytes = b"") -> None:
        self.inbox.feed(topic, payload, attachment)  # as if it had arrived on ``topic`` (for tests and tools)

    def take_until(self, end: float) -> int:
        """Sleep to ``end``, then take what was queued (each sample with its arrival time); a held set point wakes
        the sleep when due (``pacer``: it would be superseded by the next cycle's otherwise)."""
        return sleep_and_drain(lambda: self.poll(0.0), end, self.pacer.due_at)

    def poll(self, timeout: float) -> int:
        held = self.pacer.due_at()
        if held is not None:  # a held set point goes out when due, also while no sample arrives
            timeout = min(timeout, held - time.monotonic())
        items = self.inbox.take(timeout)
        n = self._take(items) if items else 0
        if held is not None:
            self._send_due()
        return n

    def _take(self, items: list[Sample]) -> int:
        """Decode the queued samples of the locked vehicle into the telemetry; returns how many were taken."""
        n = 0
        tel, tap, codecs, meter_add = self.telemetry, self.tap, self._codecs, self.meter.add
        header, target = CDR_LE_HEADER[:2], self.target_system
        for topic, payload, att, now in items:  # now: when the sample was queued (its arrival)
            gid = att[17:33] if len(att) >= 33 else None
            if gid is not None:
                if self.gid is None:
                    if topic != "/fmu/out/vehicle_status":
                        continue  # not locked yet: only vehicle_status says which PX4 is ours
                elif gid != self.gid:
                    self.ignored += 1  # another PX4 on the domain
                    continue
            codec = codecs.get(topic)
            if codec is None:
                continue  # a topic the link does not read (fed by a tool or test)
            try:
                if payload[:2] != header:
                    raise CdrError(f"{topic}: encapsulation {payload[:2].hex()} is not CDR little endian (0001)")
                ours = tel.take(topic, codec, payload, now, target, offset=4)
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
                stalled = self.stall.status(now, self.armed, self.offboard, tel.status.failsafe, self.mode)
                if stalled is not None:
                    raise PeerLost(f"{self.url}: {stalled}")
            self._last_alive = now
            meter_add(topic, now)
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
                f"{now - self._last_alive:.1f} s (limit {timeout:g} s): "
                + ("PX4 went silent (tiltlink is the router)" if self.router else "PX4 or the router went away")
            )

    def mark_alive(self, now: float) -> None:
        self._last_alive = now

    @property
    def mode(self) -> str:
        st = self.telemetry.status
        name = NAV_STATE_NAMES.get(st.nav_state, "?")
        return f"nav_state {st.nav_state} {name}" + (", failsafe" if st.failsafe else "")

    def status_texts(self) -> Sequence[tuple[str, str]]:
        watch = self.watch
        if watch.sources is None and watch.judge(self.meter.counts) and watch.sources is not None:
            self._texts.append(("INFO", f"PX4's pose topics are sending; telemetry sources: {watch.sources.line()}"))
            self._texts.extend(("WARN", text) for text in watch.warnings(self.meter.rate(ODOMETRY)))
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
        """Put the set point now, or hold it as the newest until the pacing lets it go (``pacer``)."""
        item = self.pacer.offer((commands, time_usec), time.monotonic())
        if item is not None:
            self._send(*item)

    def _send_due(self) -> None:
        item = self.pacer.due(time.monotonic())
        if item is not None:
            self._send(*item)

    def _send(self, commands: Commands, time_usec: int) -> None:
        self.stall.published(time.monotonic())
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
        used = [t for t in POSE_TOPICS if t in wall]
        got = ", ".join(f"{t.rsplit('/', 1)[1]} {wall[t]:g} Hz" for t in used) or "nothing"
        fr = self.telemetry.flight_rates()
        tel = self.telemetry
        differenced = (
            f"; {tel.n_differenced} of {tel.n_att} attitude samples with differenced rates" if tel.n_differenced else ""
        )
        return (
            f"telemetry (PX4's own rates over Zenoh; {requested_hz:g} Hz control): {got} wall clock; attitude "
            f"{fr['attitude']:g} Hz, position {fr['position']:g} Hz of PX4's clock; sources: "
            f"{choose_sources(used).line()}{differenced}"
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
