"""The agent's endpoint: ``xrce:udp:HOST:PORT`` and the bound socket PX4's client sends to, or
``xrce:serial:PATH[:BAUD][:crtscts]``, PX4's client on a UART (``UXRCE_DDS_CFG`` = TELEM2): a
``tiltlink.link.serial_port.FramedSerialPort``, Micro XRCE-DDS's serial framing behind a datagram-socket face.

PX4 is the client: it sends first (pings to ``UXRCE_DDS_AG_IP``:``UXRCE_DDS_PRT``, SITL 127.0.0.1:8888 or
``PX4_UXRCE_DDS_PORT``) and the agent answers to where each datagram came from, so the agent only binds.
The port is bound exclusively (no SO_REUSEADDR): with a MicroXRCEAgent (or a second tiltlink) already on it,
PX4's datagrams would go to either; tiltlink refuses instead, with what to do.
"""

from __future__ import annotations

import errno
import socket

from tiltlink.link.arrival import RCVBUF_BYTES
from tiltlink.link.errors import BadAddress, LinkError
from tiltlink.link.serial_port import FramedSerialPort, SerialEndpoint, parse_serial

DEFAULT_HOST, DEFAULT_PORT = "0.0.0.0", 8888
DEVICE_WAIT = 5.0
"""[s] a serial device missing at bind is waited for this long (USB enumerating after the autopilot booted)."""


def parse_url(url: str) -> tuple[str, int] | SerialEndpoint:
    """``xrce:udp:HOST:PORT`` (``xrce:`` alone: 0.0.0.0:8888, ``xrce:udp:PORT``: 0.0.0.0) -> (host, port);
    ``xrce:serial:PATH[:BAUD][:crtscts]`` -> SerialEndpoint."""
    if not url.startswith("xrce:"):
        raise BadAddress(f"not an XRCE connection string: {url!r} (expected xrce:udp:HOST:PORT)")
    rest = url[len("xrce:") :].strip()
    if not rest:
        return DEFAULT_HOST, DEFAULT_PORT
    proto, _, addr = rest.partition(":")
    if proto == "serial":
        return parse_serial(addr, url)
    if proto != "udp":
        raise BadAddress(f"{url!r}: expected xrce:udp:HOST:PORT or xrce:serial:PATH[:BAUD]")
    host, colon, port = addr.rpartition(":")
    if not colon:
        host, port = DEFAULT_HOST, addr
    if not port.isdigit() or not 0 < int(port) < 65536:
        raise BadAddress(f"{url!r}: bad port {port!r} (expected xrce:udp:HOST:PORT, e.g. xrce:udp:0.0.0.0:8888)")
    return host or DEFAULT_HOST, int(port)


def bind(url: str) -> socket.socket:
    """A non-blocking UDP socket bound to ``url``'s address. LinkError when the port is taken (say what to do),
    BadAddress for an unknown host. A serial ``url``: the open FramedSerialPort (LinkError when the device is
    in use or still missing after DEVICE_WAIT)."""
    parsed = parse_url(url)
    if isinstance(parsed, SerialEndpoint):
        framed = FramedSerialPort(parsed)
        framed.open(DEVICE_WAIT)
        return framed  # type: ignore[return-value]  # datagram-socket-like: recvfrom, sendto, fileno, close
    host, port = parsed
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, port))
    except socket.gaierror as exc:
        s.close()
        raise BadAddress(f"cannot use {url}: unknown host {host!r} ({exc.strerror or exc})") from None
    except OSError as exc:
        s.close()
        if exc.errno == errno.EADDRINUSE:
            raise LinkError(
                f"cannot bind {url}: UDP port {port} is in use (a MicroXRCEAgent or another tiltlink on it?). "
                "Stop it, or choose another port with --connect xrce:udp:HOST:PORT and point PX4 there "
                "(UXRCE_DDS_PRT; SITL: PX4_UXRCE_DDS_PORT)."
            ) from None
        raise LinkError(f"cannot bind {url}: {exc.strerror or exc}") from None
    s.setblocking(False)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
    return s


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "DEVICE_WAIT", "bind", "parse_url"]
