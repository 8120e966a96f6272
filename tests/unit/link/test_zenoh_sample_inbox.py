"""``SampleInbox``: what Zenoh's threads queue comes out on the bridge's thread whole and in order."""

from __future__ import annotations

import threading
import time

from tiltlink.link.zenoh.inbox import SampleInbox


def test_take_returns_everything_queued_in_order() -> None:
    inbox = SampleInbox(0, ())
    assert inbox.take(0.0) == []
    for k in range(5):
        inbox.feed("/fmu/out/vehicle_odometry", bytes([k]), b"", arrival=10.0 + k)
    assert [(p, t) for _, p, _, t in inbox.take(0.0)] == [(bytes([k]), 10.0 + k) for k in range(5)]
    assert inbox.take(0.0) == []


def test_take_waits_for_a_sample_from_another_thread() -> None:
    inbox = SampleInbox(0, ())
    t = threading.Timer(0.05, lambda: [inbox.feed("/fmu/out/vehicle_attitude", b"x%d" % k) for k in range(3)])
    t.start()
    try:
        got = inbox.take(10.0)  # returns at the first sample; the rest is this take's or the next ones'
        for _ in range(3):
            if len(got) < 3:
                got += inbox.take(10.0)
    finally:
        t.cancel()
    assert [p for _, p, _, _ in got] == [b"x0", b"x1", b"x2"]


def test_the_handler_queues_only_the_topics_it_knows_by_key() -> None:
    inbox = SampleInbox(3, (("/fmu/out/vehicle_odometry", "px4_msgs::msg::dds_::VehicleOdometry_"),))

    class _Bytes:
        def __init__(self, b: bytes) -> None:
            self.b = b

        def to_bytes(self) -> bytes:
            return self.b

    class _Sample:
        def __init__(self, key: str) -> None:
            self.key_expr, self.payload, self.attachment = key, _Bytes(b"p"), None

    head = next(iter(inbox._by_head))
    on_sample = inbox.sample_handler()
    on_sample(_Sample(head + "/extra"))  # type: ignore[arg-type]
    on_sample(_Sample("3/fmu/out/vehicle_status/Other"))  # type: ignore[arg-type]
    before = time.monotonic()
    on_sample(_Sample(head + "/extra"))  # type: ignore[arg-type]
    after = time.monotonic()
    (first, second) = inbox.take(0.0)
    assert first[:3] == second[:3] == ("/fmu/out/vehicle_odometry", b"p", b"")
    assert first[3] <= before <= second[3] <= after  # stamped with its arrival on Zenoh's thread, as queued
