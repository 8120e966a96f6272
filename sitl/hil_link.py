"""The simulator's end of one autopilot's HIL TCP connection: bytes out and messages in, no protocol decisions.

``send`` is ``sendall`` on a non-blocking socket with a timeout; ``receive`` polls briefly right after a step
went out (the answer usually comes within tens of microseconds), then waits in select(), and splits what came
with tiltlink.wire.mavlink_framing's fast path for HIL_ACTUATOR_CONTROLS before pymavlink's parser. A second
client trying to connect meanwhile is refused (one autopilot at a time).
"""

from __future__ import annotations

import select
import socket
import time
from collections.abc import Callable
from typing import Protocol

from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.mavlink_framing import split_actuator_frames

__all__ = ["SEND_TIMEOUT", "HilLink", "IssueCounter"]

SEND_TIMEOUT = 5.0
"""[s] a send may wait for room in the socket buffer before the link counts as lost."""


class IssueCounter(Protocol):
    """Where bad input is counted (``sitl.sim.Issues``)."""

    def add(self, kind: str, detail: str, n: int = 1) -> None: ...


def _decoder() -> mavlink.MAVLink:
    dec = mavlink.MAVLink(None)
    dec.robust_parsing = True
    return dec


class HilLink:
    """One connected autopilot client (``conn``, non-blocking) and the listening socket (``listener``)."""

    def __init__(
        self, conn: socket.socket, listener: socket.socket, issues: IssueCounter, say: Callable[[str], None]
    ) -> None:
        self.conn = conn
        self.listener = listener
        self.issues = issues
        self.say = say
        self.dec = _decoder()
        self._next_listener_check = 0.0

    def pending(self) -> int:
        """Bytes of an unfinished packet the parser holds."""
        return self.dec.buf_len()

    def send(self, buf: bytes | bytearray) -> None:
        """``sendall`` on the non-blocking connection: one send() syscall when the buffer takes it all (always,
        in practice); otherwise wait for room up to ``SEND_TIMEOUT`` (then TimeoutError, as the blocking socket
        with a timeout raised before; its timeout made CPython poll() before every send and recv)."""
        conn = self.conn
        try:
            sent = conn.send(buf)
        except BlockingIOError:
            sent = 0
        if sent == len(buf):
            return
        view = memoryview(buf)[sent:]
        deadline = time.monotonic() + SEND_TIMEOUT
        while view:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([], [conn], [], left)[1]:
                raise TimeoutError("timed out")
            try:
                view = view[conn.send(view) :]
            except BlockingIOError:
                pass

    def refuse_second_client(self) -> None:
        extra, addr = self.listener.accept()
        extra.close()
        self.say(f"refused a second client from {addr[0]}:{addr[1]} (one at a time)")

    def _spin_recv(self, spin: float) -> bytes | None:
        """Up to ``spin`` [s] of non-blocking reads: the bytes, or None when nothing came (then wait in select).

        Used right after a step went out: the answer usually comes within tens of microseconds, far less than
        what sleeping in select() and being woken costs here (for both sides: a sleeping peer makes the
        autopilot's send() pay for the wakeup); the listener is still checked every 0.1 s.
        """
        conn = self.conn
        recv = conn.recv
        clock = time.perf_counter
        end = clock() + spin
        while True:
            try:
                data = recv(65536)
                break
            except BlockingIOError:
                if clock() > end:
                    return None
        now = time.monotonic()
        if now >= self._next_listener_check:
            self._next_listener_check = now + 0.1
            if select.select([self.listener], [], [], 0.0)[0]:
                self.refuse_second_client()
        return data

    def receive(self, timeout: float, spin: float = 0.0) -> list[object] | None:
        """Messages that arrived within timeout [s]; None when the client closed the link."""
        data = self._spin_recv(spin) if spin > 0.0 else None
        if data is None:
            ready, _, _ = select.select([self.conn, self.listener], [], [], timeout)
            if self.listener in ready:
                self.refuse_second_client()
            if self.conn not in ready:
                return []
            try:
                data = self.conn.recv(65536)
            except BlockingIOError:
                return []
        if not data:
            self.say("client disconnected")
            return None
        msgs: list[object] = []
        if not self.dec.buf_len():  # the fast path, unless pymavlink holds an unfinished packet
            fast, used = split_actuator_frames(data)
            msgs += fast
            if used == len(data):
                return msgs
            data = data[used:]
        try:
            msgs.extend(self.dec.parse_buffer(data) or [])
            return msgs
        except Exception as exc:  # pymavlink can raise on pathological input even in robust mode
            self.issues.add("garbage", f"parser error {exc!r}")
            self.dec = _decoder()
            return msgs  # the valid frames the fast path took before the garbage
