"""The Zenoh side of the role: a client session to a router, as PX4's zenoh module opens one.

PX4 is a Zenoh **client** of a router (default ``tcp/127.0.0.1:7447``) and does not scout; it retries the router
every 5 s until one answers, and after the router goes away it reconnects by itself. Here: a client session
with multicast scouting off; :meth:`ZenohSession.open` retries every ``retry`` seconds until the router
answers, and the session's own reconnection (Zenoh's ``connect/retry``, set to the same period) brings it back
after a router restart, with the subscriber, the publishers and the liveliness tokens declared again by Zenoh.

Declared once connected: one subscriber on ``<domain>/fmu/in/**`` (samples go to a queue for the main loop;
the autopilot dispatches by exact key and counts the others), one publisher per output topic (exact key), and
PX4's liveliness tokens: the node token and one MP / MS token per published / subscribed topic.
"""

from __future__ import annotations

import json
import queue
import random
import threading
from collections.abc import Callable, Sequence
from typing import Any

import zenoh

from tiltlink.wire.zenoh_names import ZenohTopic as Topic
from tiltlink.wire.zenoh_names import encode_attachment, entity_token, node_token

__all__ = ["Sample", "ZenohSession", "client_config", "locator_port", "trailing_bytes"]

Sample = tuple[str, bytes]
"""(key expression, payload) as received."""


def locator_port(locator: str) -> int | None:
    """The port of a Zenoh locator such as ``tcp/127.0.0.1:7447`` (None if it names none)."""
    tail = locator.split("#", 1)[0].rpartition(":")[2]
    return int(tail) if tail.isdigit() else None


def trailing_bytes(body_size: int, rng: random.Random) -> bytes:
    """What PX4 appends after a CDR body (its buffer's uninitialized rest): 24 bytes and the pad to 8, random."""
    return rng.randbytes(24 + (-(4 + body_size)) % 8)


def client_config(connect: str, retry: float, batch_size: int | None = None) -> zenoh.Config:
    """The client session of PX4's zenoh module: ``connect``, retried every ``retry`` s, no scouting; ``batch_size``
    (bytes) for the largest batch it sends and accepts (PX4 builds zenoh-pico with 256)."""
    cfg = zenoh.Config()
    if batch_size is not None:  # PX4 builds zenoh-pico with 256: every set point sample is a batch of its own
        cfg.insert_json5("transport/link/tx/batch_size", json.dumps(batch_size))
    period_ms = max(1, round(retry * 1000.0))
    cfg.insert_json5("mode", json.dumps("client"))
    cfg.insert_json5("connect/endpoints", json.dumps([connect]))
    cfg.insert_json5("connect/retry", json.dumps(
        {"period_init_ms": period_ms, "period_max_ms": period_ms, "period_increase_factor": 1.0}))  # fmt: skip
    cfg.insert_json5("scouting/multicast/enabled", "false")
    return cfg


class ZenohSession:
    """One client session carrying the autopilot's topics (see the module docstring)."""

    def __init__(
        self,
        connect: str,
        domain: int,
        gid: bytes,
        outputs: Sequence[Topic],
        inputs: Sequence[Topic],
        retry: float = 5.0,
        report: Callable[[str], None] = print,
        batch_size: int | None = None,
    ) -> None:
        self.connect = connect
        self.domain = domain
        self.gid = gid
        self.outputs = list(outputs)
        self.inputs = list(inputs)
        self.retry = retry
        self.report = report
        self.batch_size = batch_size  # None: Zenoh's default (64 KB); the link negotiates the smaller side's
        self.samples: queue.Queue[Sample] = queue.Queue()
        """Received samples, in order, for the main loop. (Not a SimpleQueue: on CPython 3.11 its get(timeout)
        never returns once a signal interrupted it, so SIGTERM would hang the main loop.)"""
        self.session: zenoh.Session | None = None
        self.connected = False
        self.zid = ""
        self._publishers: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._keep: list[Any] = []  # subscriber and tokens: alive while referenced
        self._rng = random.Random(gid)
        self.put_errors = 0

    # -- connection -----------------------------------------------------------------------------------------
    def open(self, stop: threading.Event | None = None) -> bool:
        """Open the session, retrying every ``retry`` s until the router answers; False if ``stop`` was set."""
        said = False
        while stop is None or not stop.is_set():
            try:
                self.session = zenoh.open(client_config(self.connect, self.retry, self.batch_size))
                break
            except zenoh.ZError as exc:
                if not said:
                    self.report(f"zenoh: no router at {self.connect} yet ({_first_line(exc)}); "
                                f"trying again every {self.retry:g} s")  # fmt: skip
                    said = True
                if stop is not None:
                    stop.wait(self.retry)
                else:
                    threading.Event().wait(self.retry)
        if self.session is None:
            return False
        self.zid = str(self.session.info.zid()).zfill(32)
        self._declare(self.session)
        self.connected = True
        return True

    def _declare(self, s: zenoh.Session) -> None:
        samples = self.samples

        def on_sample(sample: zenoh.Sample) -> None:
            samples.put((str(sample.key_expr), sample.payload.to_bytes()))

        self._keep.append(s.declare_subscriber(f"{self.domain}/fmu/in/**", on_sample))
        lv = s.liveliness()
        self._keep.append(lv.declare_token(node_token(self.domain, self.zid, self.gid)))
        for topic in self.inputs:
            self._keep.append(lv.declare_token(entity_token(self.domain, self.zid, self.gid, topic, "MS")))
        for topic in self.outputs:
            self._publishers[topic.name] = s.declare_publisher(topic.key(self.domain))
            self._seq[topic.name] = 0
            self._keep.append(lv.declare_token(entity_token(self.domain, self.zid, self.gid, topic, "MP")))

    def router_present(self) -> bool:
        """Whether the session has a router right now."""
        s = self.session
        return s is not None and not s.is_closed() and any(True for _ in s.info.routers_zid())

    def close(self) -> None:
        s, self.session = self.session, None
        self._keep.clear()
        self._publishers.clear()
        self.connected = False
        if s is not None and not s.is_closed():
            s.close()

    # -- output ---------------------------------------------------------------------------------------------
    def put(self, topic: Topic, payload: bytes, time_us: int) -> None:
        """Publish ``payload`` (header + body) on ``topic`` with PX4's trailing bytes and attachment."""
        pub = self._publishers.get(topic.name)
        if pub is None:
            return
        seq = self._seq[topic.name] + 1
        self._seq[topic.name] = seq
        data = payload + trailing_bytes(topic.layout.size, self._rng)
        try:
            pub.put(data, attachment=encode_attachment(seq, time_us, self.gid))
        except zenoh.ZError:
            self.put_errors += 1  # no router at the moment: PX4 drops the sample too


def _first_line(exc: BaseException) -> str:
    text = str(exc).split(" at ", 1)[0].strip()
    return text.splitlines()[0] if text else type(exc).__name__
