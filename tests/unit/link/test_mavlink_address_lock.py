"""The MAVLink link lets no one in: it locks onto the vehicle's address, parses each datagram on its own, takes
every frame of the vehicle as proof of life, binds exclusively and reads a bounded amount per poll."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import pytest

from tiltlink.link.errors import LinkError
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.link.mavlink.transport import MAX_READS, Link
from tiltlink.wire.mavlink import mavlink, new_parser


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Sender:
    """A UDP endpoint speaking MAVLink as ``sysid``."""

    def __init__(self, port: int, sysid: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.5)
        self.to = ("127.0.0.1", port)
        self.mav = new_parser(sysid, 1)

    @property
    def addr(self) -> tuple[str, int]:
        return ("127.0.0.1", self.sock.getsockname()[1])

    def frame(self, msg: object) -> bytes:
        buf = msg.pack(self.mav)  # type: ignore[attr-defined]
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return bytes(buf)

    def send(self, msg: object) -> None:
        self.sock.sendto(self.frame(msg), self.to)

    def heartbeat(self, armed: bool) -> None:
        self.send(mavlink.MAVLink_heartbeat_message(2, 12, 1 | (128 if armed else 0), 6 << 16, 4, 3))


@pytest.fixture
def link() -> Iterator[Link]:
    ln = Link(f"udpin:127.0.0.1:{_free_port()}", target_system=1)
    ln.open()
    yield ln
    ln.close()


def _poll(ln: Link | Connection, seconds: float = 0.1) -> list:
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        out += ln.poll(0.01)
    return out


def test_a_spoofed_heartbeat_from_another_address_is_a_conflict_not_the_peer(link: Link) -> None:
    px4, spoofer = Sender(link.endpoint.port), Sender(link.endpoint.port)
    conn = Connection(link)  # what the vehicle says, above the transport's filters
    px4.heartbeat(armed=True)
    _poll(conn)
    assert link.locked == px4.addr and link.peer == px4.addr
    for _ in range(5):
        spoofer.heartbeat(armed=False)  # "the autopilot disarmed", from another port
    _poll(conn)
    assert conn.heartbeat.base_mode & 128, "the spoofed disarmed heartbeat must not replace the vehicle's"
    assert link.conflicts == {spoofer.addr: 5}
    link.send_heartbeat()  # set points and our heartbeat go to the locked address only
    assert px4.sock.recv(300) and _nothing(spoofer.sock)


def _nothing(sock: socket.socket) -> bool:
    sock.settimeout(0.1)
    try:
        sock.recv(300)
    except TimeoutError:
        return True
    return False


def test_a_junk_datagram_does_not_eat_the_frames_after_it(link: Link) -> None:
    px4 = Sender(link.endpoint.port)
    px4.sock.sendto(b"\xfd\x40\x00\x00\x07\x01\x01\x00\x00\x00junk", px4.to)  # a frame start that never ends
    for _ in range(10):
        px4.heartbeat(armed=False)
    got = [m for m in _poll(link) if m.get_type() == "HEARTBEAT"]
    assert len(got) == 10 and link.frames.bad >= 1


def test_a_stray_frame_start_inside_a_datagram_does_not_hide_the_frames_after_it(link: Link) -> None:
    px4 = Sender(link.endpoint.port)
    hb = px4.frame(mavlink.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3))
    px4.sock.sendto(b"\xfd\xff" + hb + hb, px4.to)  # 0xfd with a 255-byte payload length, then two real frames
    got = [m for m in _poll(link) if m.get_type() == "HEARTBEAT"]
    assert len(got) == 2


def test_every_frame_of_the_locked_vehicle_is_proof_of_life(link: Link) -> None:
    px4 = Sender(link.endpoint.port)
    px4.heartbeat(armed=True)
    _poll(link, 0.05)
    time.sleep(0.3)
    px4.send(mavlink.MAVLink_attitude_quaternion_message(1, 1, 0, 0, 0, 0, 0, 0, (0.0,) * 4))
    _poll(link, 0.05)
    assert link.heartbeat_age() < 0.2, "telemetry from the vehicle keeps it alive between heartbeats"


def test_the_udp_port_is_bound_exclusively(link: Link) -> None:
    second = Link(link.url, target_system=1)
    with pytest.raises(LinkError, match="address is in use"):
        second.open()


def test_a_flood_is_read_in_bounded_bites(link: Link) -> None:
    px4 = Sender(link.endpoint.port)
    frame = px4.frame(mavlink.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3))
    for _ in range(3 * MAX_READS):
        px4.sock.sendto(frame, px4.to)
    time.sleep(0.1)
    first = link.poll(0.0)
    assert len(first) == MAX_READS  # one frame per datagram: the rest waits for the next poll
    assert len(first) + len(_poll(link)) == 3 * MAX_READS  # nothing is lost while it fits the socket buffer
