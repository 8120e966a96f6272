"""``SampleInbox``: the handoff of PX4's Zenoh samples and liveliness tokens from Zenoh's threads to the bridge's.

Zenoh runs each subscriber's callback on a thread of its own; the callback here only queues ``(topic, payload,
attachment, arrival)``, arrival being ``time.monotonic()`` on Zenoh's thread as the sample is queued: a sample the
bridge takes after sleeping to its deadline keeps the time it arrived, and staleness is judged by it. The
bridge's thread takes what is queued (``take``) and decodes it. The queue is a ``queue.SimpleQueue``: its
``put`` and its blocking ``get`` run in C, where a deque with a ``threading.Event`` (a Python-level condition
and lock per wait and per set) cost the bridge's thread several Python calls per sample. All topics come
through one subscriber, so they are queued in the order PX4 published them (with one subscriber per topic,
samples of different topics were queued in an order of their threads' making).
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Iterable

import zenoh

from tiltlink.wire.zenoh_names import Endpoint, parse_token, ros_type

#: one queued sample: (ROS topic, CDR payload, attachment, arrival [s, time.monotonic])
Sample = tuple[str, bytes, bytes, float]


class SampleInbox:
    """Samples of PX4's ``topics`` (ROS names with their uORB type names) on ``domain``, queued by Zenoh's threads;
    ``endpoints``: the topics PX4 announced by liveliness token (ROS name -> ``Endpoint``)."""

    def __init__(self, domain: int, topics: Iterable[tuple[str, str]]) -> None:
        self.domain = int(domain)
        self.endpoints: dict[str, Endpoint] = {}
        self._queue: queue.SimpleQueue[Sample] = queue.SimpleQueue()
        #: the key's ``<domain>/fmu/out/<name>/<type>`` head -> the ROS topic
        self._by_head = {f"{self.domain}/{name.lstrip('/')}/{ros_type(type_name)}": name for name, type_name in topics}

    def on_token(self, sample: zenoh.Sample) -> None:
        """The liveliness subscriber's callback: remember each topic PX4 announces on our domain."""
        if sample.kind != zenoh.SampleKind.PUT:
            return
        ep = parse_token(str(sample.key_expr))
        if ep is not None and ep.domain == self.domain:
            self.endpoints.setdefault(ep.topic, ep)

    def sample_handler(self) -> Callable[[zenoh.Sample], None]:
        """The one callback of every PX4 topic: the topic by the key's head (any other key, e.g. a topic under
        another message type, is dropped), queued with its payload and attachment."""
        put, by_head, clock = self._queue.put, self._by_head, time.monotonic

        def on_sample(sample: zenoh.Sample) -> None:
            topic = by_head.get("/".join(str(sample.key_expr).split("/", 5)[:5]))
            if topic is None:
                return
            att = sample.attachment
            put((topic, sample.payload.to_bytes(), att.to_bytes() if att is not None else b"", clock()))

        return on_sample

    def feed(self, topic: str, payload: bytes, attachment: bytes = b"", arrival: float | None = None) -> None:
        """Queue one sample as if it had arrived on ``topic`` at ``arrival`` (default now; what the subscriber does,
        for tests and tools)."""
        self._queue.put((topic, payload, attachment, time.monotonic() if arrival is None else arrival))

    def take(self, timeout: float) -> list[Sample]:
        """Everything queued, in order, after waiting up to ``timeout`` [s] for the first sample (none: [])."""
        q = self._queue
        if q.empty():
            if timeout <= 0.0:
                return []
            try:
                first = q.get(timeout=timeout)
            except queue.Empty:
                return []
            out = [first]
        else:
            out = []
        get = q.get_nowait
        while not q.empty():
            out.append(get())
        return out


__all__ = ["Sample", "SampleInbox"]
