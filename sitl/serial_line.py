"""The autopilot role on a serial line (``--serial PATH[:BAUD]``), paced as a UART sends.

``PATH`` is a serial device (a USB adapter looped to the companion's), or ``pty:LINK``: the role makes a
pseudo-terminal pair, keeps the master and points the symlink ``LINK`` at the slave, which tiltlink opens as
it would /dev/serial/by-id/... (a test needs nothing else). Output is paced at the baud rate (10 bits per byte)
by a writer thread, through a transmit buffer of ``TX_BUFFER`` bytes: a frame that does not fit is dropped whole
and counted, as PX4's MAVLink and uXRCE-DDS client drop what the UART's buffer cannot take, so a rate the line
cannot carry shows up as loss and latency here as it would on the vehicle. Input is read as it comes.

``--serial-unplug AT:FOR`` (pty only, a fault): AT wall seconds after the start the line goes away (the master
is replaced, so tiltlink's end hangs up, and the symlink is removed), and FOR seconds later the symlink points at
the new pty: a USB cable pulled and plugged back, the same by-id name coming back.

The line looks like a datagram socket to the role's loops (``fileno``, ``recvfrom``, ``sendto``): over MAVLink
a "datagram" is whatever bytes arrived (a stream), over uXRCE-DDS ``FramedLine`` turns frames into messages.
"""

from __future__ import annotations

import os
import termios
import threading
import time
import tty

from tiltlink.wire.xrce.serial_framing import AGENT_ADDRESS, CLIENT_ADDRESS, Frame, FrameDecoder, encode_frame

__all__ = ["DEFAULT_BAUD", "TX_BUFFER", "FramedLine", "SerialLine", "parse_serial", "parse_unplug"]

DEFAULT_BAUD = 921600
TX_BUFFER = 4096
"""[bytes] the transmit buffer in front of the paced line (the order of a flight controller's UART buffer)."""
_SLICE = 0.001  # [s] of line time written at once


def parse_serial(text: str) -> tuple[str, int]:
    """``PATH[:BAUD]`` (``pty:LINK[:BAUD]``) -> (path, baud); ValueError with the syntax."""
    path, _, baud = text.rpartition(":")
    if not path or not baud.isdigit():
        path, baud = text, str(DEFAULT_BAUD)
    if not path or path == "pty:" or int(baud) <= 0:
        raise ValueError(f"expected PATH[:BAUD] or pty:LINK[:BAUD], got {text!r}")
    return path, int(baud)


def parse_unplug(text: str) -> tuple[float, float]:
    """``AT:FOR`` [s] -> (at, for); ValueError."""
    at, _, span = text.partition(":")
    try:
        a, b = float(at), float(span)
    except ValueError:
        raise ValueError(f"expected AT:FOR in seconds, got {text!r}") from None
    if not (a >= 0 and b >= 0):
        raise ValueError(f"expected AT:FOR >= 0, got {text!r}")
    return a, b


def _raw(fd: int, baud: int | None) -> None:
    tty.setraw(fd)
    attrs = termios.tcgetattr(fd)
    attrs[2] |= termios.CLOCAL | termios.CREAD
    speed = getattr(termios, f"B{baud}", None) if baud else None
    if speed is not None:
        attrs[4] = attrs[5] = speed
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


class SerialLine:
    """One end of a serial line, output paced at ``baud``; ``unplug``: (at, for) [s] (pty only)."""

    def __init__(self, path: str, baud: int, unplug: tuple[float, float] | None = None) -> None:
        self.path, self.baud = path, baud
        self.bytes_per_second = baud / 10.0
        self.link: str | None = path[len("pty:") :] if path.startswith("pty:") else None
        if unplug is not None and self.link is None:
            raise ValueError("--serial-unplug needs a pty:LINK line")
        self.slave = -1
        if self.link is not None:
            self.fd, self.slave = os.openpty()
            _raw(self.slave, baud)
            self._point_link()
        else:
            self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            _raw(self.fd, baud)
        os.set_blocking(self.fd, False)
        self._queue = bytearray()
        self._cond = threading.Condition()
        self._stop = False
        self.dropped_frames = 0
        self.unplugs = 0
        t0 = time.monotonic()
        self._unplug_at = t0 + unplug[0] if unplug else None
        self._replug_at: float | None = None
        self._unplug_for = unplug[1] if unplug else 0.0
        self._writer = threading.Thread(target=self._write_loop, name="serial-writer", daemon=True)
        self._writer.start()

    @property
    def name(self) -> str:
        return self.link or self.path

    def _point_link(self) -> None:
        assert self.link is not None
        tmp = f"{self.link}.tmp{os.getpid()}"
        os.symlink(os.ttyname(self.slave), tmp)
        os.replace(tmp, self.link)

    # -- socket-like ------------------------------------------------------------------------------------------
    def fileno(self) -> int:
        return self.fd

    def recvfrom(self, n: int) -> tuple[bytes, tuple[str, int]]:
        try:
            data = os.read(self.fd, n)
        except (BlockingIOError, InterruptedError):
            raise BlockingIOError from None
        except OSError:  # EIO: nobody has the other end open
            raise BlockingIOError from None
        if not data:
            raise BlockingIOError
        return data, (self.name, self.baud)

    def sendto(self, buf: bytes, addr: object = None) -> int:
        """Queue ``buf`` (one frame) for the paced line; dropped whole when the transmit buffer is full."""
        with self._cond:
            if len(self._queue) + len(buf) > TX_BUFFER:
                self.dropped_frames += 1
                return 0
            self._queue += buf
            self._cond.notify()
        return len(buf)

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._writer.join(timeout=1.0)
        for fd in (self.fd, self.slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        if self.link is not None:
            try:
                if os.path.islink(self.link):
                    os.unlink(self.link)
            except OSError:
                pass

    # -- the writer thread --------------------------------------------------------------------------------------
    def _write_loop(self) -> None:
        bps = self.bytes_per_second
        line_free = time.monotonic()  # when the line has sent everything written so far
        chunk_max = max(16, int(bps * _SLICE))
        while True:
            with self._cond:
                if self._stop:
                    return
                if not self._queue:
                    self._cond.wait(timeout=0.05)
                now = time.monotonic()
                self._faults(now)
                if not self._queue or line_free > now:
                    chunk = b""
                else:
                    chunk = bytes(self._queue[:chunk_max])
                    del self._queue[:chunk_max]
            if not chunk:
                if line_free > now:
                    time.sleep(min(line_free - now, 0.01))
                continue
            try:
                os.write(self.fd, chunk)
            except OSError:
                pass  # nobody reading and the pty's buffer full, or no other end: lost, as on a wire
            line_free = max(line_free, now - 2 * _SLICE) + len(chunk) / bps

    def _faults(self, now: float) -> None:
        if self._unplug_at is not None and now >= self._unplug_at:
            self._unplug_at = None
            self._replug_at = now + self._unplug_for
            self.unplugs += 1
            master, slave = os.openpty()
            _raw(slave, self.baud)
            os.set_blocking(master, False)
            os.dup2(master, self.fd)  # the old master closes: tiltlink's end hangs up; the fd number stays
            os.close(master)
            os.close(self.slave)
            self.slave = slave
            self._queue.clear()
            assert self.link is not None
            try:
                os.unlink(self.link)
            except OSError:
                pass
        if self._replug_at is not None and now >= self._replug_at:
            self._replug_at = None
            self._point_link()


class FramedLine:
    """PX4's uXRCE-DDS client end of a serial line: ``sendto`` frames one XRCE message (client 1 -> agent 0),
    ``recvfrom`` gives the agent's messages one at a time (frames that do not decode are counted in
    ``decoder``)."""

    def __init__(self, line: SerialLine) -> None:
        self.line = line
        self.decoder = FrameDecoder(CLIENT_ADDRESS)
        self._frames: list[Frame] = []

    def fileno(self) -> int:
        return self.line.fileno()

    def recvfrom(self, n: int) -> tuple[bytes, tuple[str, int]]:
        if not self._frames:
            self._frames = self.decoder.feed(self.line.recvfrom(65536)[0])
            if not self._frames:
                raise BlockingIOError
        return self._frames.pop(0).payload, (self.line.name, self.line.baud)

    def sendto(self, payload: bytes, addr: object = None) -> int:
        return self.line.sendto(encode_frame(payload, CLIENT_ADDRESS, AGENT_ADDRESS))

    def close(self) -> None:
        self.line.close()
