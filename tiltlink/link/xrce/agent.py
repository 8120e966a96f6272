"""The agent's side of the wire: one UDP socket, one ``AgentSession`` and the topics PX4 announced in it.

Datagrams in give the samples PX4 published, by ROS topic name with the layout to decode them
(``tiltlink.link.xrce.topics``: chosen once per session, at its first sample, when every entity exists); samples
out go to PX4's reader of a ROS topic. Everything else the session answers itself (pings, CREATEs, time sync,
acknowledgements, retransmissions). Time sync is answered with PX4's own clock (``echo_client_clock``), so
PX4's timestamps reach tiltlink unchanged, as over its other bridges.
"""

from __future__ import annotations

import select
import socket
import time
from collections.abc import Hashable, Iterable, Sequence
from typing import Any

from tiltlink.link.arrival import ANC_SPACE, RxStamps, enable_rx_stamps
from tiltlink.link.xrce import endpoint
from tiltlink.link.xrce.events import ClientConnected, ClientDisconnected, EntityCreated, ReaderReady, SampleReceived
from tiltlink.link.xrce.session import AgentSession
from tiltlink.link.xrce.topics import Resolved, TopicError, TopicMap, resolve
from tiltlink.wire.cdr import Layout
from tiltlink.wire.xrce.objects import ObjectKind

_DRAIN = 512  # datagrams read per poll at most (PX4 sends about 370/s)


class Agent:
    """PX4's agent on ``url`` (``xrce:udp:HOST:PORT``) for the ROS topics ``needed``; ``px4_version``: the
    layouts of that version instead of the ones PX4's names imply."""

    def __init__(self, url: str, needed: Iterable[str], px4_version: str | None = None) -> None:
        endpoint.parse_url(url)  # BadAddress now rather than at open
        self.url = url
        self.needed = tuple(needed)
        self.px4_version = px4_version
        self.session = AgentSession(echo_client_clock=True)
        self.topics = TopicMap()
        self.resolved: Resolved | None = None
        self.error: str | None = None  # what PX4 announced that cannot be flown (TopicError)
        self.sock: socket.socket | None = None
        self.peer: Hashable | None = None  # PX4's address, once its session is up
        self.sessions = 0  # CREATE_CLIENTs accepted (more than one: PX4 re-created its session)
        self.ignored = 0  # datagrams and submessages from a second client
        self.datagrams_in = 0
        self.datagrams_out = 0
        self.unsent = 0  # samples PX4 had no reader for (yet), or no session was up
        self.last_alive = 0.0  # [s] monotonic: the last datagram of PX4's session
        self.last_entity = 0.0  # [s] monotonic: the last CREATE or READ_DATA of PX4's session
        self.participant: str | None = None  # the name PX4 gave its participant (``/px4_micro_xrce_dds``)
        self.texts: list[tuple[str, str]] = []
        self.rx_stamped = False  # UDP with the kernel's receive time of each datagram (``drain``): set by ``bind``

    def bind(self) -> None:
        if self.sock is None:
            self.sock = endpoint.bind(self.url)
            self.rx_stamped = type(self.sock) is socket.socket and enable_rx_stamps(self.sock)

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    @property
    def bad(self) -> int:
        """Datagrams and submessages that did not decode."""
        return self.session.bad_datagrams + self.session.bad_submessages

    # -- in ---------------------------------------------------------------------------------------------------
    def receive(self, timeout: float) -> list[tuple[str, Layout, bytes]]:
        """Wait up to ``timeout`` [s] for datagrams, answer them; the samples of ``needed`` topics among them as
        (ROS topic, layout, body)."""
        sock = self.sock
        if sock is None:
            return []
        if timeout > 0.0:
            try:
                select.select([sock], [], [], timeout)
            except (OSError, ValueError):
                return []
        samples: list[tuple[str, Layout, bytes]] = []
        for _ in range(_DRAIN):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP port unreachable from an earlier send
                continue
            samples += self.handle(data, addr)
        self._send_due()
        return samples

    def drain(self, arrivals: list[float]) -> list[tuple[str, Layout, bytes]]:
        """UDP, without waiting: every datagram pending (at most ``_DRAIN``) answered as ``receive`` does, each
        sample's arrival [s, monotonic] appended to ``arrivals`` (the kernel's stamp, ``tiltlink.link.arrival``)."""
        sock = self.sock
        if sock is None:
            return []
        stamps = RxStamps()
        recvmsg, handle, arrival = sock.recvmsg, self.handle, stamps.arrival
        samples: list[tuple[str, Layout, bytes]] = []
        for _ in range(_DRAIN):
            try:
                data, anc, _flags, addr = recvmsg(65535, ANC_SPACE)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP port unreachable from an earlier send
                continue
            t = arrival(anc)
            got = handle(data, addr, t)
            if got:
                samples += got
                arrivals.extend([t] * len(got))
        self._send_due()
        return samples

    def _send_due(self) -> None:
        """What the session has due now (heartbeats, acknowledgements, retransmissions), sent to its client."""
        session = self.session
        if session.connected:
            due = session.tick(time.monotonic_ns())
            if due:
                self.send(due, session.address)

    def handle(self, data: bytes, addr: Hashable, arrival: float = 0.0) -> list[tuple[str, Layout, bytes]]:
        """One datagram from ``addr`` (arrived at ``arrival`` [s, monotonic]; 0: now): answered (``send``), its
        samples of ``needed`` topics returned."""
        session = self.session
        self.datagrams_in += 1
        ignored = session.ignored
        if not arrival:
            arrival = time.monotonic()
        out = session.receive(data, addr, int(arrival * 1e9))
        self.send(out.replies, addr)
        if session.ignored != ignored:
            self.ignored += session.ignored - ignored
        elif session.connected and addr == session.address:
            self.last_alive = arrival
        samples: list[tuple[str, Layout, bytes]] = []
        for event in out.events:
            if isinstance(event, SampleReceived):
                sample = self._sample(event.topic, event.body)
                if sample is not None:
                    samples.append(sample)
            else:
                self._event(event, addr)
        return samples

    def _event(self, event: object, addr: Hashable) -> None:
        if isinstance(event, (EntityCreated, ReaderReady)):
            self.last_entity = time.monotonic()
        if isinstance(event, EntityCreated):
            if event.kind == ObjectKind.PARTICIPANT:
                self.participant = event.name
            elif event.kind == ObjectKind.TOPIC and event.name:
                self.topics.add_topic(event.name)
            elif event.kind in (ObjectKind.REPLIER, ObjectKind.REQUESTER):
                self.topics.service = True
        elif isinstance(event, ClientConnected):
            self.sessions += 1
            if self.sessions > 1:
                self.texts.append(("WARN", f"PX4 created a new uXRCE-DDS session (key {event.client_key.hex()})"))
            self.topics, self.resolved, self.peer, self.participant = TopicMap(), None, addr, None
            self.last_entity = time.monotonic()
        elif isinstance(event, ClientDisconnected):
            self.texts.append(("WARN", "PX4 deleted its uXRCE-DDS session (it got no answers to its pings)"))

    def _sample(self, dds_name: str, body: bytes) -> tuple[str, Layout, bytes] | None:
        topic = self.topics.ros.get(dds_name)
        if topic is None:
            return None  # a topic tiltlink does not read
        if self.resolved is None:
            try:
                self.resolved = resolve(self.topics, self.needed, self.px4_version)
            except TopicError as exc:
                self.error = str(exc)
                return None
        layout = self.resolved.layouts.get(topic)
        return None if layout is None else (topic, layout, body)

    def missing(self, out: Sequence[str], into: Sequence[str]) -> list[str]:
        """Of PX4's publications ``out`` and subscriptions ``into`` (ROS names), those it has not announced or
        (subscriptions) not asked samples of yet."""
        routes = self.session.routes
        gone = [t for t in out if t not in self.topics.dds]
        return gone + [t for t in into if self.topics.dds.get(t) not in routes]

    # -- out --------------------------------------------------------------------------------------------------
    def send(self, datagrams: Sequence[bytes], addr: Any) -> None:
        sock = self.sock
        if sock is None or addr is None:
            return
        for d in datagrams:
            try:
                sock.sendto(d, addr)
                self.datagrams_out += 1
            except OSError:
                pass  # PX4 gone (ICMP) or the buffer full: the reliable streams resend, best effort is best effort

    def publish(self, topic: str, body: bytes) -> bool:
        """One sample to PX4's reader of ROS topic ``topic``; False (counted in ``unsent``) when there is none."""
        dds_name = self.topics.dds.get(topic)
        datagram = self.session.publish(dds_name, body, time.monotonic_ns()) if dds_name else None
        if datagram is None:
            self.unsent += 1
            return False
        self.send((datagram,), self.session.address)
        return True


__all__ = ["Agent"]
