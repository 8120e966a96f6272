"""The MAVLink transport: sockets, framing, filtering, delivery, measured rates. What the delivered messages
mean (heartbeat, acks, parameters, status texts, telemetry) is handled above it (``inbox.Connection``).

Connection strings follow pymavlink's network forms: ``udpin:HOST:PORT`` (bind and answer whoever speaks
first; ``udp:`` is the same), ``udpout:HOST:PORT`` (send to that address), ``tcp:HOST:PORT`` (connect),
``tcpin:HOST:PORT`` (listen for one client); ``serial:PATH[:BAUD][:crtscts]`` is a byte stream like TCP over
``tiltlink.link.serial_port.SerialPort`` (socket-like, reopened after it went away). The link uses its own
non-blocking socket and a preconfigured pymavlink parser (``parse_buffer`` on raw bytes) rather than ``mavutil``
connections: one recv, one parse, no per-message bookkeeping beyond the filters below.

Only messages from the configured target system (and component, unless it is 0 = any) are returned; the rest
are counted in ``ignored`` and dropped. Over UDP the link locks onto the address of the vehicle's first heartbeat:
from then on, frames claiming the target system from any other address are a system id conflict (counted in
``conflicts``, dropped, never the peer), set points go only to the locked address, and every valid frame from it
is proof of life. A datagram is parsed on its own (a partial frame is not carried into the next one; only TCP
carries bytes over), and one poll reads at most ``MAX_READS`` datagrams so a flood cannot starve the loop. A UDP
socket carries the kernel's receive time of each datagram (``tiltlink.link.arrival``): ``drain`` reads what
arrived while the bridge slept and stamps each message with when it arrived, not when it was read.
With a ``Signing`` (``--signing-key``) every frame is checked before all of this (unsigned, MAVLink 1, forged
or replayed frames are counted in ``signing.rejected`` and dropped) and every frame sent is signed; without one,
signed frames are accepted unchecked, as PX4 without a key does.
"""

from __future__ import annotations

import errno
import select
import socket
import time
from typing import Any

from tiltlink.link.arrival import ANC_SPACE, RxStamps, enable_rx_stamps
from tiltlink.link.errors import BadAddress, LinkError, PeerLost
from tiltlink.link.mavlink.endpoint import Endpoint, connect_tcp, parse_url
from tiltlink.link.rates import RateMeter
from tiltlink.link.serial_port import SerialEndpoint, SerialPort
from tiltlink.link.wire_tap import WireTap
from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.mavlink_framing import FramePacker, FrameParser, RawMessage
from tiltlink.wire.signing import IFLAG_SIGNED, Signing, wall_timestamp

HEARTBEAT_ID = mavlink.MAVLINK_MSG_ID_HEARTBEAT
#: datagrams / stream reads handled per poll at most; the rest waits in the socket buffer for the next poll
MAX_READS = 64
#: datagrams one ``drain`` reads at most (a period's worth at the lowest rates; the rest waits for the next drain)
MAX_DRAIN = 1024

#: HEARTBEAT.type values of components that are not the vehicle (their heartbeats are not tracked)
_NOT_A_VEHICLE = frozenset(
    (
        mavlink.MAV_TYPE_GCS,
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink.MAV_TYPE_GIMBAL,
        mavlink.MAV_TYPE_CAMERA,
        mavlink.MAV_TYPE_ADSB,
    )
)


class Link:
    """One MAVLink peer over UDP or TCP, listened to only for ``target_system``/``target_component``.

    ``poll(timeout)`` returns the accepted messages that arrived (waiting up to ``timeout`` [s] for the first
    byte); ``send(msg)`` packs and sends one message. ``last_heartbeat`` [s, time.monotonic]: the peer's last
    proof of life; ``heartbeat_component``: the component whose heartbeats count (the vehicle's). ``tap`` (a
    ``WireTap``) can be set to record every accepted message ("in", a pymavlink message or a ``RawMessage``) and
    every sent message ("out"). Accepted frames are returned as ``RawMessage`` (``raw_ids``: unpacked only),
    skipped (``skip_ids``, or every id outside ``decode_ids`` when that is given: counted in ``meter`` and
    recorded, never decoded nor returned) or decoded into pymavlink messages (the rest).
    """

    def __init__(
        self,
        url: str,
        target_system: int = 1,
        target_component: int = 0,
        src_system: int = 255,
        src_component: int = 190,
        raw_ids: frozenset[int] = frozenset(),
        skip_ids: frozenset[int] = frozenset(),
        decode_ids: frozenset[int] | None = None,
        any_message_is_alive: bool = False,
        signing: Signing | None = None,
    ) -> None:
        self.endpoint = parse_url(url)
        self.signing = signing  # with a key: only correctly signed MAVLink 2 frames count, ours are signed
        self.peer_signs = False  # the vehicle's heartbeat came signed (noticed without a key, for the hint)
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.mav = new_parser(src_system, src_component)  # encoder (sequence numbers, packing)
        self.frames = FrameParser()
        self.raw_ids = frozenset(raw_ids)  # returned as RawMessage (unpacked, decoded only on demand)
        self.skip_ids = frozenset(skip_ids)  # counted, not returned (unless recording)
        # when given: the only ids decoded into pymavlink messages (HEARTBEAT always); the rest not in raw_ids
        # is skipped like skip_ids, so a stream nobody reads costs a frame check and a count, not a decode
        self.decode_ids = None if decode_ids is None else frozenset(decode_ids) | {HEARTBEAT_ID}
        self.sock: socket.socket | None = None
        self._listen: socket.socket | None = None
        self.peer: tuple[str, int] | None = None  # where we send
        self.locked: tuple[str, int] | None = None  # UDP: the vehicle's address, from its first heartbeat
        self.conflicts: dict[tuple[str, int], int] = {}  # other addresses claiming the target system -> frames
        self.ignored = 0
        self.ignored_from: dict[tuple[int, int], int] = {}
        self.meter = RateMeter()
        self.last_heartbeat = 0.0
        self.heartbeat_component: int | None = int(target_component) or None
        # simulators need not send HEARTBEAT (PX4's HIL protocol starts with HIL_SENSOR): their stream is the pulse
        self.any_message_is_alive = any_message_is_alive
        # a byte stream (serial, TCP) once the vehicle's heartbeat came: its every frame is proof of life, as over
        # UDP once locked (PX4 sends HEARTBEAT at 1 Hz: a --peer-timeout below that would count only heartbeats)
        self.stream_heard = False
        self.tap: WireTap | None = None  # recording: every accepted and sent frame, undecoded
        self.sent = 0
        self._stream = self.endpoint.kind in ("tcp", "tcpin", "serial")  # a byte stream, not datagrams
        self._udp = not self._stream
        self.rx_stamped = False  # UDP with the kernel's receive stamps (``drain``): set by ``open``

    # -- connection --------------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        return self.endpoint.url

    def open(self, timeout: float = 5.0) -> None:
        """Open the socket (TCP: connect, retrying refused connections until ``timeout`` [s]; serial: wait as
        long for the device)."""
        ep = self.endpoint
        if isinstance(ep, SerialEndpoint):
            port = SerialPort(ep)
            port.open(timeout)
            self.sock = port  # type: ignore[assignment]  # socket-like: recv, sendall, fileno
            return
        try:
            if ep.kind == "udpin":
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind((ep.host, ep.port))  # exclusively (no SO_REUSEADDR): a second bridge gets "address in use"
                self.sock = s
            elif ep.kind == "udpout":
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                s.bind(("0.0.0.0" if ep.host not in ("127.0.0.1", "localhost") else "127.0.0.1", 0))
                self.sock = s
                self.peer = (ep.host, ep.port)
            elif ep.kind == "tcp":
                self.sock = connect_tcp(ep, timeout)
                self.peer = (ep.host, ep.port)
            else:  # tcpin
                ls = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                ls.bind((ep.host, ep.port))
                ls.listen(1)
                ls.settimeout(timeout)
                try:
                    s, addr = ls.accept()
                except TimeoutError:
                    ls.close()
                    raise LinkError(f"no client connected to {ep.url} within {timeout:g} s") from None
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self._listen = ls
                self.sock = s
                self.peer = addr
        except socket.gaierror as exc:
            raise BadAddress(f"cannot use {ep.url}: unknown host {ep.host!r} ({exc.strerror or exc})") from None
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise LinkError(
                    f"cannot bind {ep.url}: the address is in use (another bridge or ground station "
                    "on it?). Choose another port with --connect."
                ) from None
            raise LinkError(f"cannot open {ep.url}: {exc.strerror or exc}") from None
        assert self.sock is not None
        self.sock.setblocking(False)
        if self._udp:
            self.rx_stamped = enable_rx_stamps(self.sock)

    def close(self) -> None:
        for s in (self.sock, self._listen):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        self.sock = None
        self._listen = None

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- receiving ---------------------------------------------------------------------------------------
    def _read(self) -> tuple[bytes, tuple[str, int] | None] | None:
        """One datagram (with its source) or chunk of stream bytes, or None when nothing is pending."""
        sock = self.sock
        assert sock is not None
        try:
            if self._stream:
                data = sock.recv(65536)
                if not data:
                    raise PeerLost(f"{self.url}: the peer closed the TCP connection")
                return data, None
            return sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return None
        except ConnectionRefusedError:
            return None  # UDP: an ICMP "port unreachable" for an earlier send; the peer is not up (yet)
        except ConnectionResetError:
            raise PeerLost(f"{self.url}: the peer reset the connection") from None

    @property
    def stream(self) -> bool:
        return self._stream

    def poll(self, timeout: float = 0.0) -> list[Any]:
        """The accepted messages now pending (at most ``MAX_READS`` reads), after waiting up to ``timeout`` [s]
        for the first data.

        UDP: one select, then non-blocking ``recvfrom`` until the socket is drained (Python has no recvmmsg),
        each datagram parsed as it comes."""
        sock = self.sock
        if timeout > 0.0:
            r, _, _ = select.select((sock,), (), (), timeout)
            if not r:
                return []
        out: list[Any] = []
        if not self._stream:
            recvfrom, parse = sock.recvfrom, self._parse  # type: ignore[union-attr]
            for _ in range(MAX_READS):
                try:
                    data, addr = recvfrom(65535)
                except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                    break  # drained, or an ICMP "port unreachable" for an earlier send (``_read``)
                except ConnectionResetError:
                    raise PeerLost(f"{self.url}: the peer reset the connection") from None
                parse(data, out, addr)
            return out
        got = self._read()
        if got is None:
            return out
        reads = 1
        while True:
            data, addr = got
            self._parse(data, out, addr)
            if len(data) < 65536 or reads >= MAX_READS:
                break  # drained (a short stream read), or enough for this poll: the rest is the next poll's
            got = self._read()
            if got is None:
                break
            reads += 1
        return out

    def drain(self, arrivals: list[float]) -> list[Any]:
        """UDP: the accepted messages of every datagram pending now (at most ``MAX_DRAIN``), without waiting; each
        message's arrival [s, monotonic] is appended to ``arrivals`` (the kernel's receive stamp when
        ``rx_stamped``, else the drain's start)."""
        sock = self.sock
        assert sock is not None and self._udp
        stamps = RxStamps()
        recvmsg, parse, arrival = sock.recvmsg, self._parse, stamps.arrival
        out: list[Any] = []
        for _ in range(MAX_DRAIN):
            try:
                data, anc, _flags, addr = recvmsg(65535, ANC_SPACE)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                break  # drained, or an ICMP "port unreachable" for an earlier send (``_read``)
            except ConnectionResetError:
                raise PeerLost(f"{self.url}: the peer reset the connection") from None
            n = len(out)
            t = arrival(anc)
            parse(data, out, addr, t)
            if len(out) > n:
                arrivals.extend([t] * (len(out) - n))
        return out

    def _parse(self, data: bytes, out: list[Any], addr: tuple[str, int] | None = None, now: float = 0.0) -> None:
        """The accepted messages of ``data`` appended to ``out``; ``now``: its arrival [s, monotonic] (0: now)."""
        frames = self.frames.feed(data, keep_tail=self._stream)
        if not frames:
            return
        signing = self.signing
        if signing is not None:  # before anything else: a rejected frame is neither the peer nor a conflict
            frames = [f for f in frames if signing.check(f[0], f[2], f[3]) is None]
        if not now:
            now = time.monotonic()
        locked = self.locked
        ts, tc = self.target_system, self.target_component
        raw_ids, skip_ids, decode_ids, tap = self.raw_ids, self.skip_ids, self.decode_ids, self.tap
        fp = self.frames
        meter_add = self.meter.add
        alive = locked is not None or self.any_message_is_alive or self.stream_heard
        for frame, msg_id, sysid, compid in frames:
            if sysid != ts or (tc and compid != tc):
                self.ignored += 1
                key = (sysid, compid)
                self.ignored_from[key] = self.ignored_from.get(key, 0) + 1
                continue
            if locked is not None and addr != locked:
                self.conflicts[addr] = self.conflicts.get(addr, 0) + 1  # type: ignore[index]
                continue
            if alive:
                self.last_heartbeat = now  # every valid frame of the vehicle is proof of life
            elif addr is not None and self.endpoint.kind == "udpin":
                self.peer = addr  # before the lock: answer whoever speaks as the target system (not garbage)
            if msg_id in raw_ids:
                m: Any = RawMessage(fp, frame, msg_id, sysid, compid)
                name = m.name
            elif msg_id in skip_ids or (decode_ids is not None and msg_id not in decode_ids):
                meter_add(fp.name(msg_id), now)
                if tap is not None:
                    tap.add("in", RawMessage(fp, frame, msg_id, sysid, compid))
                continue
            else:
                m = fp.decode(frame, msg_id)
                name = m.get_type()
                if msg_id == HEARTBEAT_ID and (
                    self.heartbeat_component == compid
                    or (self.heartbeat_component is None and m.type not in _NOT_A_VEHICLE)
                ):
                    # the vehicle's heartbeat (the first component seen, or the target component): proof of life,
                    # and over UDP the address to lock onto; a camera's or gimbal's is neither
                    self.heartbeat_component = compid
                    self.last_heartbeat = now
                    self.peer_signs = frame[0] == 0xFD and bool(frame[2] & IFLAG_SIGNED)
                    if locked is None and addr is not None:
                        self.locked = locked = self.peer = addr  # the vehicle: lock onto it
                        alive = True
                    elif self._stream:  # a point-to-point byte stream: the vehicle is all that speaks as it
                        self.stream_heard = alive = True
            meter_add(name, now)
            if tap is not None:
                tap.add("in", m)
            out.append(m)

    # -- sending -----------------------------------------------------------------------------------------
    def send(self, msg: Any) -> bytes:
        """Pack ``msg`` with the next sequence number and send it; returns the bytes sent."""
        mav = self.mav
        buf = msg.pack(mav)
        mav.seq = (mav.seq + 1) & 0xFF
        if self.signing is not None:
            buf = self.signing.sign_packed(buf, wall_timestamp(time.time()))
        self.send_bytes(buf)
        if self.tap is not None:
            self.tap.add("out", msg)
        return buf

    def send_frame(self, packer: FramePacker, values: tuple) -> bytes:
        """Pack ``values`` (wire order) with ``packer`` and the next sequence number, send; returns the bytes."""
        mav = self.mav
        signing = self.signing
        if signing is None:
            buf = packer.pack(values, mav.seq, mav.srcSystem, mav.srcComponent)
        else:
            frame = packer.pack(values, mav.seq, mav.srcSystem, mav.srcComponent, IFLAG_SIGNED)
            buf = signing.sign(frame, wall_timestamp(time.time()))
        mav.seq = (mav.seq + 1) & 0xFF
        self.send_bytes(buf)
        if self.tap is not None:
            self.tap.add("out", RawMessage(self.frames, buf, packer.msg_id, mav.srcSystem, mav.srcComponent))
        return buf

    def send_bytes(self, buf: bytes) -> None:
        sock = self.sock
        assert sock is not None
        try:
            if self._udp:
                peer = self.peer
                if peer is None:
                    return  # udpin before the peer spoke: nobody to send to yet
                sock.sendto(buf, peer)
            else:
                sock.sendall(buf)
            self.sent += 1
        except (BlockingIOError, ConnectionRefusedError):
            pass  # UDP peer not (yet) listening, or a full buffer: drop, like a radio would
        except (BrokenPipeError, ConnectionResetError):
            raise PeerLost(f"{self.url}: the peer closed the connection") from None

    def send_heartbeat(self) -> None:
        """Our HEARTBEAT: an onboard controller (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID)."""
        self.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
            )
        )

    # -- liveness ----------------------------------------------------------------------------------------
    def heartbeat_age(self, now: float | None = None) -> float:
        """Seconds since the target's last HEARTBEAT (inf before the first)."""
        if self.last_heartbeat == 0.0:
            return float("inf")
        return (time.monotonic() if now is None else now) - self.last_heartbeat


__all__ = ["HEARTBEAT_ID", "MAX_READS", "Endpoint", "Link", "LinkError", "PeerLost", "RateMeter", "parse_url"]
