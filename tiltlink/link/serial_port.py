"""A serial port for the vehicle links: ``serial:PATH[:BAUD][:crtscts]`` (MAVLink) and
``xrce:serial:PATH[:BAUD][:crtscts]`` (PX4's uXRCE-DDS client), e.g. PX4's TELEM2 on a companion computer.

The device is opened with termios directly rather than pyserial: the link wants one non-blocking file
descriptor for ``select`` and ``os.read``/``os.write`` on it, which is all pyserial's POSIX class wraps (with a
``select`` of its own per read), and raw 8N1 at one baud rate is six termios fields. The port is opened
exclusively: ``flock`` (which also holds against root, unlike ``TIOCEXCL``, also set) refuses a second tiltlink,
MAVProxy or ModemManager on the same device with one line. No flow control unless ``:crtscts``; CLOCAL, so the
port opens without modem lines.

``SerialPort`` looks like a stream socket to the MAVLink transport (``recv``, ``sendall``, ``fileno``) and
heals itself: a read error or a hang-up (USB unplugged, the autopilot rebooting) raises ``PeerLost`` once, the
descriptor is closed, and from then on every ``recv``/``sendall`` tries to open the same path again (at most
every ``REOPEN_PERIOD``; a /dev/serial/by-id name comes back when the device does) while ``fileno`` gives a pipe
that never becomes readable, so ``select`` simply waits. Writes never block: what the driver's buffer cannot
take is dropped and counted (``dropped``), as a radio drops.
"""

from __future__ import annotations

import errno
import fcntl
import os
import termios
import time
from collections import deque
from dataclasses import dataclass
from typing import NoReturn

from tiltlink.link.errors import BadAddress, LinkError, PeerLost
from tiltlink.wire.xrce.serial_framing import AGENT_ADDRESS, Frame, FrameDecoder, encode_frame

__all__ = [
    "BAUDS",
    "DEFAULT_BAUD",
    "REOPEN_PERIOD",
    "FramedSerialPort",
    "SerialEndpoint",
    "SerialPort",
    "open_device",
    "parse_serial",
]

DEFAULT_BAUD = 921600
"""PX4's usual TELEM2 rate for a companion computer (SER_TEL2_BAUD)."""
REOPEN_PERIOD = 0.25
"""[s] between attempts to open a port that went away."""
BAUDS = {
    int(name[1:]): getattr(termios, name)
    for name in dir(termios)
    if name.startswith("B") and name[1:].isdigit() and int(name[1:]) >= 1200
}
"""The baud rates termios knows here [baud] -> its speed constant."""
_MISSING = (errno.ENOENT, errno.ENXIO, errno.ENODEV, errno.EIO)  # not there (yet): worth waiting for


@dataclass(frozen=True)
class SerialEndpoint:
    """A parsed serial device: ``path``, ``baud`` [bit/s], ``crtscts`` (hardware flow control)."""

    path: str
    baud: int = DEFAULT_BAUD
    crtscts: bool = False

    kind = "serial"  # as Endpoint.kind

    @property
    def url(self) -> str:
        return f"serial:{self.path}:{self.baud}" + (":crtscts" if self.crtscts else "")

    @property
    def bytes_per_second(self) -> float:
        """What the line carries: 10 bits per byte (start, 8 data, stop)."""
        return self.baud / 10.0


def parse_serial(spec: str, url: str | None = None) -> SerialEndpoint:
    """``PATH[:BAUD][:crtscts]`` (the part after ``serial:``) -> SerialEndpoint; BadAddress with the syntax when
    it does not parse. Read from the right, so a /dev/serial/by-path name with colons stays one path."""
    where = url or f"serial:{spec}"
    parts = spec.strip().split(":")
    crtscts = False
    if len(parts) > 1 and parts[-1].lower() in ("crtscts", "rtscts"):
        crtscts = True
        parts.pop()
    baud = DEFAULT_BAUD
    if len(parts) > 1 and parts[-1].isdigit():
        baud = int(parts.pop())
        if baud not in BAUDS:
            near = ", ".join(str(b) for b in sorted(BAUDS) if b >= 57600)
            raise BadAddress(f"{where}: unsupported baud rate {baud} (use one of {near})")
    path = ":".join(parts)
    if not path or (len(parts) > 1 and parts[-1] == ""):
        raise BadAddress(f"{where}: expected serial:PATH[:BAUD][:crtscts], e.g. serial:/dev/ttyACM0:921600")
    return SerialEndpoint(path, baud, crtscts)


def _configure(fd: int, ep: SerialEndpoint) -> None:
    """Raw 8N1 at ``ep.baud``: no echo, no line editing, no CR/NL mapping, no software flow control."""
    attrs = termios.tcgetattr(fd)
    attrs[0] = 0  # iflag
    attrs[1] = 0  # oflag
    attrs[2] = termios.CS8 | termios.CREAD | termios.CLOCAL | (termios.CRTSCTS if ep.crtscts else 0)
    attrs[3] = 0  # lflag
    attrs[4] = attrs[5] = BAUDS[ep.baud]
    attrs[6][termios.VMIN] = 1  # with O_NONBLOCK: EAGAIN when empty, so a read of 0 bytes means a hang-up
    attrs[6][termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, attrs)
    termios.tcflush(fd, termios.TCIFLUSH)  # what waited in the driver is from before us


def open_device(ep: SerialEndpoint) -> int:
    """The configured, exclusively locked descriptor of ``ep``. LinkError (one line) when it is missing, in use,
    not a serial device or not permitted."""
    try:
        fd = os.open(ep.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    except OSError as exc:
        if exc.errno in _MISSING:
            raise _Missing(f"{ep.url}: no such device (plugged in? see ls /dev/serial/by-id/)") from None
        if exc.errno == errno.EACCES:
            raise LinkError(
                f"{ep.url}: permission denied (add yourself to the dialout group, or a udev rule)"
            ) from None
        raise LinkError(f"cannot open {ep.url}: {exc.strerror or exc}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LinkError(
                f"{ep.path} is in use by another program (a second tiltlink, MAVProxy, ModemManager?): stop it first"
            ) from None
        try:
            fcntl.ioctl(fd, termios.TIOCEXCL)
            _configure(fd, ep)
        except termios.error as exc:
            raise LinkError(f"{ep.url}: not a serial device ({exc.args[-1]})") from None
        except OSError as exc:
            raise LinkError(f"{ep.url}: not a serial device ({exc.strerror or exc})") from None
    except BaseException:
        os.close(fd)
        raise
    return fd


class _Missing(LinkError):
    """The device is not there (yet)."""


class SerialPort:
    """One serial device, stream-socket-like and self-healing (see the module docstring)."""

    def __init__(self, endpoint: SerialEndpoint) -> None:
        self.endpoint = endpoint
        self.fd: int | None = None
        self.gone: str | None = None  # why the port went away (None while open)
        self.reopened = 0
        self.dropped = 0  # bytes the driver could not take
        self.bytes_in = 0
        self.bytes_out = 0
        self._idle_r, self._idle_w = -1, -1
        self._next_try = 0.0

    @property
    def url(self) -> str:
        return self.endpoint.url

    def open(self, timeout: float = 0.0) -> None:
        """Open the device, waiting up to ``timeout`` [s] for it to appear. LinkError when it does not, or it
        is in use, or not a serial device."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.fd = open_device(self.endpoint)
                self.gone = None
                return
            except _Missing:
                if time.monotonic() >= deadline:
                    raise
                time.sleep(0.05)

    def close(self) -> None:
        for fd in (self.fd, self._idle_r, self._idle_w):
            if fd is not None and fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.fd = None
        self._idle_r = self._idle_w = -1

    # -- socket-like ----------------------------------------------------------------------------------------
    def fileno(self) -> int:
        if self.fd is not None:
            return self.fd
        if self._idle_r < 0:
            self._idle_r, self._idle_w = os.pipe()  # never written: select on it just waits
        return self._idle_r

    def setblocking(self, flag: bool) -> None:
        """The descriptor is always non-blocking (socket compatibility)."""

    def recv(self, n: int) -> bytes:
        """Bytes waiting (BlockingIOError when none); PeerLost once when the port goes away."""
        fd = self.fd
        if fd is None:
            self.revive()
            raise BlockingIOError
        try:
            data = os.read(fd, n)
        except (BlockingIOError, InterruptedError):
            raise BlockingIOError from None
        except OSError as exc:
            self._lost(f"read error: {exc.strerror or exc}")
        if not data:
            self._lost("hung up")
        self.bytes_in += len(data)
        return data

    def sendall(self, buf: bytes) -> None:
        """Write ``buf`` without blocking: what the driver cannot take now is dropped (counted)."""
        fd = self.fd
        if fd is None:
            self.revive()
            fd = self.fd
            if fd is None:
                self.dropped += len(buf)
                return
        try:
            n = os.write(fd, buf)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError as exc:
            self._lost(f"write error: {exc.strerror or exc}")
        self.bytes_out += n
        self.dropped += len(buf) - n

    # -- going away and coming back -----------------------------------------------------------------------
    def _lost(self, why: str) -> NoReturn:
        if self.fd is not None:
            try:
                os.close(self.fd)
            except OSError:
                pass
        self.fd = None
        self.gone = why
        self._next_try = time.monotonic() + REOPEN_PERIOD
        raise PeerLost(f"{self.url}: the serial port went away ({why}; unplugged, or the autopilot rebooted?)")

    def revive(self) -> bool:
        """After a loss: try to open the same path again (at most every REOPEN_PERIOD); True when open."""
        if self.fd is not None:
            return True
        now = time.monotonic()
        if now < self._next_try:
            return False
        self._next_try = now + REOPEN_PERIOD
        try:
            self.fd = open_device(self.endpoint)
        except LinkError:
            return False
        self.gone = None
        self.reopened += 1
        return True


class FramedSerialPort:
    """A serial port carrying Micro XRCE-DDS's serial frames (``tiltlink.wire.xrce.serial_framing``), looking
    like a datagram socket to the XRCE agent: ``recvfrom`` gives one XRCE message per frame with the address
    ``("serial", source)``, ``sendto`` frames one from the agent (address 0) to that source (PX4's client: 1).
    Frames that do not decode are counted in ``decoder``; the port heals itself as ``SerialPort`` does."""

    def __init__(self, endpoint: SerialEndpoint) -> None:
        self.port = SerialPort(endpoint)
        self.decoder = FrameDecoder(AGENT_ADDRESS)
        self._frames: deque[Frame] = deque()

    @property
    def url(self) -> str:
        return "xrce:" + self.port.url

    def open(self, timeout: float = 0.0) -> None:
        self.port.open(timeout)

    def close(self) -> None:
        self.port.close()

    def fileno(self) -> int:
        return self.port.fileno()

    def setblocking(self, flag: bool) -> None:
        """Always non-blocking."""

    def recvfrom(self, n: int) -> tuple[bytes, tuple[str, int]]:
        """The next XRCE message (BlockingIOError when none is complete); PeerLost once when the port goes away."""
        frames = self._frames
        if not frames:
            frames.extend(self.decoder.feed(self.port.recv(65536)))
            if not frames:
                raise BlockingIOError
        f = frames.popleft()
        return f.payload[:n], ("serial", f.source)

    def sendto(self, payload: bytes, addr: tuple[str, int]) -> int:
        self.port.sendall(encode_frame(payload, AGENT_ADDRESS, addr[1]))
        return len(payload)
