"""MAVLink connection strings (pymavlink's network forms): ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``tcp:HOST:PORT``,
``tcpin:HOST:PORT``."""

from __future__ import annotations

from dataclasses import dataclass

from tiltlink.link.errors import LinkError


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string."""

    kind: str  # "udpin" | "udpout" | "tcp" | "tcpin"
    host: str
    port: int

    @property
    def url(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


def parse_url(url: str) -> Endpoint:
    """Parse a pymavlink-style network connection string (see module docstring)."""
    parts = url.strip().split(":")
    if len(parts) != 3:
        raise LinkError(
            f"cannot use connection string {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT, "
            "tcp:HOST:PORT or tcpin:HOST:PORT (serial links are not supported by the bridge)"
        )
    kind, host, port_s = parts
    kind = {"udp": "udpin"}.get(kind, kind)
    if kind not in ("udpin", "udpout", "tcp", "tcpin"):
        raise LinkError(f"unknown connection type {parts[0]!r} in {url!r}: use udpin, udpout, tcp or tcpin")
    try:
        port = int(port_s)
    except ValueError:
        raise LinkError(f"bad port {port_s!r} in connection string {url!r}") from None
    if not 0 <= port <= 65535:
        raise LinkError(f"port {port} out of range in {url!r}")
    return Endpoint(kind, host or "127.0.0.1", port)


__all__ = ["Endpoint", "parse_url"]
