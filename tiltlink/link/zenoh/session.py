"""The Zenoh session to PX4: a client of the router at the locator, or that router itself.

PX4's zenoh module is a client of a router (default ``tcp/127.0.0.1:7447``). When nothing answers at the
locator, tiltlink opens its own session in router mode listening there (``embed_router``), so a user needs
nothing but PX4 and tiltlink; PX4 connects to it (it retries every 5 s). Multicast scouting is off: PX4 does not
scout, and a lab network should not find our vehicle by accident.

``--zenoh-config FILE`` passes a Zenoh JSON5 config through as the base of both sessions: TLS (a ``tls/`` locator
with certificates under ``transport/link/tls``), user/password authentication and ``access_control`` in Zenoh's own
syntax. tiltlink still sets the mode and puts the ``--connect`` locator first in the endpoints.

The transmit queue (``TRANSPORT``) is sized for PX4's zenoh-pico client, which negotiates 256-byte batches: every
set point sample (about 140 bytes with its attachment and key) is then a batch of its own, so Zenoh's default of
2 batches per priority, dropped after 1 ms, overflows on a burst of 3 puts. Against a client built as PX4 builds
it, a router at those defaults stopped forwarding data to it for good within about 1 ms of such a burst (only
keep-alives went on); with 16 batches and 10 ms before a drop it held for 90 s under the same bursts. Set points
go with ``CongestionControl.BLOCK`` (``SETPOINT_QOS``; that too held 90 s, largest gap 13 ms), and
``wait_before_close`` bounds how long a put blocks on a dead link: after 100 ms with the queue full the
transport to that peer is closed and puts return at once (Zenoh's default, 5 s, would hold the control loop
that long). A ``--zenoh-config`` file's own value for any of these keys is kept.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import zenoh

from tiltlink.link.errors import LinkError

DEFAULT_LOCATOR = "tcp/127.0.0.1:7447"

_TX = "transport/link/tx/queue"
#: what tiltlink sets in both sessions' transmit queues (microseconds for the waits; see the module docstring)
TRANSPORT: Mapping[str, int] = MappingProxyType(
    {
        f"{_TX}/size/data": 16,  # batches; the set points' priority (Priority.DATA)
        f"{_TX}/congestion_control/drop/wait_before_drop": 10_000,  # what is still put with DROP
        f"{_TX}/congestion_control/block/wait_before_close": 100_000,  # a BLOCK put on a dead link, at most
    }
)
#: a client that lost its router tries again after 0.2 s, then at most every 1 s (Zenoh's default goes up to 4 s:
#: a router back after 3 s was answered 3.3 s later, with this within 0.2 s), so ``--reconnect`` resumes soon
CLIENT_RETRY: Mapping[str, float] = MappingProxyType(
    {"period_init_ms": 200, "period_max_ms": 1000, "period_increase_factor": 2.0}
)
#: publisher options for set points, offboard_control_mode and vehicle_command: never dropped by the queue, sent
#: without waiting to be batched with others, at the priority whose queue ``TRANSPORT`` sizes
SETPOINT_QOS: Mapping[str, Any] = MappingProxyType(
    {
        "congestion_control": zenoh.CongestionControl.BLOCK,
        "express": True,
        "priority": zenoh.Priority.DATA,
    }
)


def parse_locator(url: str) -> str:
    """``zenoh:tcp/127.0.0.1:7447`` (or ``zenoh:`` for the default) -> the Zenoh locator ``tcp/127.0.0.1:7447``."""
    if not url.startswith("zenoh:"):
        raise LinkError(f"not a Zenoh connection string: {url!r} (expected zenoh:tcp/HOST:PORT)")
    loc = url[len("zenoh:") :].strip() or DEFAULT_LOCATOR
    proto, sep, rest = loc.partition("/")
    host, colon, port = rest.rpartition(":")
    if not sep or proto not in ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream") or not rest:
        raise LinkError(f"bad Zenoh locator {loc!r} in {url!r}: expected e.g. tcp/127.0.0.1:7447")
    if proto != "unixsock-stream" and (not colon or not host or not port.isdigit() or not 0 < int(port) < 65536):
        raise LinkError(f"bad Zenoh locator {loc!r} in {url!r}: expected PROTO/HOST:PORT, e.g. tcp/127.0.0.1:7447")
    return loc


def _zenoh_error(exc: Exception) -> str:
    """A Zenoh error on one line, without the Rust source location."""
    text = str(exc)
    cut = text.rfind(" at /")
    if cut > 0:
        text = text[:cut]
    return " ".join(text.split())


def load_config_file(path: str) -> zenoh.Config:
    """A Zenoh config from ``path`` (Zenoh's own JSON5: TLS under ``transport/link/tls``, ``access_control``,
    ...); LinkError naming the file and Zenoh's reason (also for a key Zenoh does not know)."""
    try:
        return zenoh.Config.from_file(path)
    except zenoh.ZError as exc:
        raise LinkError(f"--zenoh-config {path}: {_zenoh_error(exc)}") from None


def _endpoints(c: zenoh.Config, key: str) -> list[str]:
    """The endpoints a config lists under ``key`` (a list; Zenoh's per-mode default dict counts as none)."""
    value = json.loads(c.get_json(key))
    return [str(e) for e in value] if isinstance(value, list) else []


def session_config(mode: str, locator: str, base: str | None = None) -> zenoh.Config:
    """The session config: ``base`` (a ``--zenoh-config`` file) or Zenoh's defaults, then what tiltlink decides:
    ``mode``; the locator added to the client's connect endpoints or the router's listen endpoints (the file's
    own endpoints stay); multicast scouting off unless the file says; the transmit queue of ``TRANSPORT``; a client's
    retries of a lost router (``CLIENT_RETRY``)."""
    c = zenoh.Config() if base is None else load_config_file(base)
    scouting_set = base is not None and json.loads(c.get_json("scouting/multicast/enabled")) is not None
    c.insert_json5("mode", json.dumps(mode))
    key = "listen/endpoints" if mode == "router" else "connect/endpoints"
    extra = [e for e in _endpoints(c, key) if e != locator] if base is not None else []
    c.insert_json5(key, json.dumps([locator, *extra]))
    if mode == "router" and (base is None or not _endpoints(c, "connect/endpoints")):
        c.insert_json5("connect/endpoints", "[]")
    if not scouting_set:
        c.insert_json5("scouting/multicast/enabled", "false")
    if mode == "client" and json.loads(c.get_json("connect/retry")) is None:
        c.insert_json5("connect/retry", json.dumps(dict(CLIENT_RETRY)))
    defaults = zenoh.Config()
    for k, v in TRANSPORT.items():
        if base is None or c.get_json(k) == defaults.get_json(k):  # (a file's own value stays)
            c.insert_json5(k, json.dumps(v))
    return c


@dataclass
class Opened:
    session: zenoh.Session
    router: bool  # True: this process is the router at the locator


def open_session(locator: str, embed_router: bool = True, config_file: str | None = None) -> Opened:
    """A client session at ``locator``; when nothing answers there and ``embed_router``, a router session
    listening on it instead; both on top of ``config_file`` (``--zenoh-config``) when given. Raises LinkError with
    the reason and the remedy."""
    try:
        return Opened(zenoh.open(session_config("client", locator, config_file)), router=False)
    except zenoh.ZError as exc:
        client_error = str(exc).split(" at ")[0]
    if not embed_router:
        raise LinkError(
            f"no Zenoh router answers at {locator} ({client_error}). Start one (zenohd), let PX4's own router "
            "run there, or drop --no-router so tiltlink runs it."
        )
    try:
        return Opened(zenoh.open(session_config("router", locator, config_file)), router=True)
    except zenoh.ZError as exc:
        raise LinkError(
            f"cannot run a Zenoh router on {locator}: {str(exc).split(' at ')[0]} (port in use by a process that is "
            "not a Zenoh router? choose another with --connect zenoh:tcp/HOST:PORT)"
        ) from None


__all__ = [
    "DEFAULT_LOCATOR",
    "SETPOINT_QOS",
    "TRANSPORT",
    "Opened",
    "load_config_file",
    "open_session",
    "parse_locator",
]
