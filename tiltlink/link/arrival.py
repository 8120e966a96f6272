"""When a UDP datagram arrived: the kernel's receive timestamp, on the monotonic clock.

In real time the bridge sleeps until its next control deadline and then drains what arrived meanwhile
(``VehicleConnection.take_until``), so the time a datagram is read is up to one sleep later than the time it
arrived. Staleness is judged by arrival time, so the links stamp each datagram with the kernel's receive time
(``SO_TIMESTAMPNS``: set when the datagram was queued on the socket, read as ancillary data by ``recvmsg``). Linux
has no monotonic variant (``SO_TIMESTAMPING`` software receive stamps are CLOCK_REALTIME as well), so the
stamp is moved onto ``time.monotonic`` by the offset between the two clocks read once per drain
(``RxStamps.offset``): a wall-clock step between a datagram's arrival and its drain would shift its arrival,
so an arrival is never later than the drain that read it (``arrival``). When no socket on the machine had
receive stamps on, Linux switches stamping on in deferred work (``net_enable_timestamp``), and a datagram queued
before that work has run is stamped when it is read. So the first datagrams after a link opens may carry their
read time, at most one sleep late: the first datagram did in 5 of 27 runs of a test that opens a socket and
sends at once. The samples then look fresher than they are, and only during the connect. Measured here:
``recvmsg`` with the stamp and its unpacking 3.3 µs per datagram against 2.5 µs for ``recvfrom`` (loaded
machine, load 6).

``SO_RCVBUF`` is raised to ``RCVBUF_BYTES`` (the kernel grants up to ``net.core.rmem_max``; the default 212 992
holds 256 small datagrams): the longest the bridge sleeps before a drain is ``MAX_SLEEP_S`` (then it drains and
sleeps on), at 9 000 datagrams/s (the MAVLink SITL's) about 180 datagrams.
"""

from __future__ import annotations

import socket
import struct
import time
from collections.abc import Callable

#: Linux's SO_TIMESTAMPNS (``asm-generic/socket.h``; Python's socket module does not name it)
SO_TIMESTAMPNS = 35
#: the ancillary buffer ``recvmsg`` needs for one ``struct timespec``
ANC_SPACE = socket.CMSG_SPACE(16)
#: [bytes] the receive buffer asked for (the kernel doubles it for its bookkeeping, capped by rmem_max)
RCVBUF_BYTES = 1 << 20
#: [s] the longest real-time sleep between two drains of a socket, whatever the control period
MAX_SLEEP_S = 0.02

_TIMESPEC = struct.Struct("@qq")


def enable_rx_stamps(sock: socket.socket) -> bool:
    """Ask for receive timestamps and a receive buffer of ``RCVBUF_BYTES`` on a UDP socket; False where the
    kernel has no SO_TIMESTAMPNS (the link then stamps a datagram when it reads it)."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    except OSError:
        pass  # the default buffer: MAX_SLEEP_S keeps a sleep's traffic inside it
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


class RxStamps:
    """Converts the kernel's receive stamps (CLOCK_REALTIME) of one drain onto ``time.monotonic``."""

    __slots__ = ("now", "offset")

    def __init__(self) -> None:
        self.now = time.monotonic()
        self.offset = self.now - time.time()

    def arrival(self, ancdata: list[tuple[int, int, bytes]]) -> float:
        """The arrival [s, monotonic] of the datagram ``recvmsg`` returned with ``ancdata`` (no stamp: now)."""
        for level, kind, data in ancdata:
            if kind == SO_TIMESTAMPNS and level == socket.SOL_SOCKET and len(data) >= 16:
                sec, nsec = _TIMESPEC.unpack_from(data)
                t = sec + nsec * 1e-9 + self.offset
                return t if t < self.now else self.now
        return self.now


def sleep_and_drain(drain: Callable[[], int], end: float, wake_at: Callable[[], float | None] | None = None) -> int:
    """Sleep until ``end`` [s, monotonic], then ``drain()`` what arrived; returns what the drains took. A sleep
    lasts ``MAX_SLEEP_S`` at most (then a drain, and on), and ends early at ``wake_at()`` (a link's own due
    work, such as a held set point, which its drain does). When ``end`` has passed already (a late cycle), one
    drain without sleeping, so that the late cycle still runs on everything that has arrived."""
    n = 0
    clock, sleep = time.monotonic, time.sleep
    now = clock()
    while True:
        if now < end:
            until = end if wake_at is None or (t := wake_at()) is None or t > end else t
            sleep(max(0.0, min(until - now, MAX_SLEEP_S)))
        n += drain()
        now = clock()
        if now >= end:
            return n


def poll_until(poll: Callable[[float], int], end: float) -> int:
    """Wait for data until ``end`` [s, monotonic], taking each arrival as it comes (``poll(timeout)``): for a
    link whose reads carry no arrival time (a byte stream), so that the read time is the arrival time."""
    n = 0
    clock = time.monotonic
    now = clock()
    while now < end:
        n += poll(end - now)
        now = clock()
    return n


__all__ = ["ANC_SPACE", "MAX_SLEEP_S", "RCVBUF_BYTES", "SO_TIMESTAMPNS", "RxStamps", "enable_rx_stamps",
           "poll_until", "sleep_and_drain"]  # fmt: skip
