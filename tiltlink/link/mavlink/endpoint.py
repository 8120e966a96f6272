"""MAVLink connection strings: pymavlink's network forms ``udpin:HOST:PORT``, ``udpout:HOST:PORT``,
``tcp:HOST:PORT``, ``tcpin:HOST:PORT``, and a serial device ``serial:PATH[:BAUD][:crtscts]``
(``tiltlink.link.serial_port``: default 921600 baud, no flow control)."""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

from tiltlink.link.errors import LinkError
from tiltlink.link.serial_port import SerialEndpoint, parse_serial


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string."""

    kind: str  # "udpin" | "udpout" | "tcp" | "tcpin"
    host: str
    port: int

    @property
    def url(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_url(url: str) -> Endpoint | SerialEndpoint:
    """Parse a connection string (see module docstring)."""
    if url.strip().startswith("serial:"):
        return parse_serial(url.strip()[len("serial:") :], url)
    if url.strip().startswith("/dev/"):
        raise LinkError(f"cannot use connection string {url!r}: a serial device is serial:{url.strip()}[:BAUD]")
    parts = url.strip().split(":")
    if len(parts) != 3:
        raise LinkError(
            f"cannot use connection string {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, "
            "tcp:HOST:PORT, tcpin:HOST:PORT or serial:PATH[:BAUD]"
        )
    kind, host, port_s = parts
    kind = {"udp": "udpin"}.get(kind, kind)
    if kind not in ("udpin", "udpout", "tcp", "tcpin"):
        raise LinkError(f"unknown connection type {parts[0]!r} in {url!r}: use udpin, udpout, tcp, tcpin or serial")
    try:
        port = int(port_s)
    except ValueError:
        raise LinkError(f"bad port {port_s!r} in connection string {url!r}") from None
    if not 0 <= port <= 65535:
        raise LinkError(f"port {port} out of range in {url!r}")
    return Endpoint(kind, host or "127.0.0.1", port)


def connect_tcp(ep: Endpoint, timeout: float) -> socket.socket:
    """A TCP connection to ``ep`` (TCP_NODELAY), retrying refused connections until ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while True:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        try:
            s.settimeout(max(0.05, deadline - time.monotonic()))
            s.connect((ep.host, ep.port))
            return s
        except (ConnectionRefusedError, TimeoutError, OSError) as exc:
            s.close()
            if time.monotonic() >= deadline:
                raise LinkError(
                    f"cannot connect to {ep.url}: {exc.strerror or exc}. Is the simulator "
                    "running and listening there? (start it first, or pass --connect URL)"
                ) from None
            time.sleep(0.05)


__all__ = ["Endpoint", "SerialEndpoint", "connect_tcp", "parse_url"]
