"""ZenohLink keeps PX4's samples in the order Zenoh received them, across topics.

zenoh-python runs each subscriber's callback on a thread of its own, so there is no order between the samples
of two subscribers (measured with eclipse-zenoh 1.10: about one in ten alternating samples of two keys swapped).
The fake session here delivers each subscriber's samples in order but the subscribers one after the other, last
declared first: the order of the link's queue is then the network's only when one subscriber carries every topic.
In lockstep the order is the step: a vehicle_attitude of step k+1 ahead of that step's vehicle_odometry made the
bridge run the step's cycle on the previous step's position.
"""

from __future__ import annotations

from typing import Any

import pytest
import zenoh

from tests.harness.paths import ROOT
from tiltlink.control.config import load_config
from tiltlink.link.zenoh import vehicle as zenoh_vehicle
from tiltlink.link.zenoh.session import Opened
from tiltlink.link.zenoh.vehicle import ZenohLink
from tiltlink.wire.uorb.topics import TELEMETRY_TOPICS
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, encode_attachment, entity_token, gid_for

ZID = "0123456789abcdef0123456789abcdef"
GID = gid_for(1)


class FakeSample:
    def __init__(self, key: str, payload: bytes = b"", attachment: bytes | None = None) -> None:
        self.key_expr = key
        self.kind = zenoh.SampleKind.PUT
        self.payload = zenoh.ZBytes(payload)
        self.attachment = None if attachment is None else zenoh.ZBytes(attachment)


class FakeSub:
    def __init__(self, key: str, callback: Any) -> None:
        self.key, self.callback = key, callback
        self.pending: list[FakeSample] = []

    def matches(self, key: str) -> bool:
        return zenoh.KeyExpr(self.key).intersects(zenoh.KeyExpr(key))  # Zenoh's own matching of the wildcards

    def undeclare(self) -> None:
        pass


class FakeSession:
    """PX4 (system 1) as the link's session sees it: its tokens at once, its samples on ``deliver``."""

    def __init__(self) -> None:
        self.subs: list[FakeSub] = []
        self.seq = 0

    def liveliness(self) -> FakeSession:
        return self

    def declare_subscriber(self, key: str, callback: Any, history: bool = False) -> FakeSub:
        if key.startswith("@ros2_lv"):  # the token subscriber: PX4's tokens, as history
            for topic in ZENOH_TOPICS.values():
                kind = "MP" if topic.name.startswith("/fmu/out/") else "MS"
                callback(FakeSample(entity_token(0, ZID, GID, topic, kind)))
            return FakeSub(key, callback)
        sub = FakeSub(key, callback)
        self.subs.append(sub)
        self.put("/fmu/out/vehicle_status", system_id=1, arming_state=1, nav_state=4)
        self.deliver()
        return sub

    def declare_publisher(self, key: str, **_: Any) -> Any:
        return self

    def close(self) -> None:
        pass

    def put(self, name: str, **fields: Any) -> None:
        topic = ZENOH_TOPICS[name]
        self.seq += 1
        sample = FakeSample(topic.key(0), topic.layout.encode(fields), encode_attachment(self.seq, 0, GID))
        for sub in self.subs:
            if sub.matches(sample.key_expr):
                sub.pending.append(sample)

    def deliver(self) -> None:
        """Each subscriber's samples in order, the subscribers last declared first (their threads' order)."""
        for sub in reversed(self.subs):
            for sample in sub.pending:
                sub.callback(sample)
            sub.pending.clear()


@pytest.fixture
def link(monkeypatch: pytest.MonkeyPatch) -> tuple[ZenohLink, FakeSession]:
    session = FakeSession()
    monkeypatch.setattr(zenoh_vehicle, "open_session", lambda *a: Opened(session, router=False))  # type: ignore[arg-type]
    geometry = load_config(ROOT / "configs" / "sih_quadx.toml").geometry
    zl = ZenohLink("torque-thrust", geometry, "zenoh:tcp/127.0.0.1:7447", lockstep=True)
    zl.open(1.0)
    zl.record_wire()
    return zl, session


def test_samples_of_different_topics_reach_the_bridge_in_the_order_received(link: Any) -> None:
    zl, session = link
    sent = []
    for k in range(1, 6):
        t_us = 4000 * k
        session.put("/fmu/out/vehicle_odometry", timestamp=t_us, timestamp_sample=t_us, pose_frame=1,
                    q=(1.0, 0.0, 0.0, 0.0), velocity_frame=1)  # fmt: skip
        session.put("/fmu/out/vehicle_attitude", timestamp=t_us, timestamp_sample=t_us, q=(1.0, 0.0, 0.0, 0.0))
        sent += [("/fmu/out/vehicle_odometry", t_us), ("/fmu/out/vehicle_attitude", t_us)]
    session.deliver()
    zl.poll(0.0)
    got = [(e.record.name, e.record.fields["timestamp_sample"]) for e in zl.tap.drain() if e.direction == "in"]
    assert got == sent
    assert zl.telemetry.t_pos == zl.telemetry.t_att == pytest.approx(0.02)


def test_keys_of_other_message_types_are_dropped(link: Any) -> None:
    zl, session = link
    sub = session.subs[-1]
    odometry = ZENOH_TOPICS["/fmu/out/vehicle_odometry"]
    wrong = odometry.key(0).replace("VehicleOdometry_", "VehicleAttitude_")
    sub.callback(FakeSample(wrong, odometry.layout.encode({"timestamp_sample": 4000, "pose_frame": 1})))
    assert zl.poll(0.0) == 0 and zl.telemetry.n_pos == 0


def test_the_one_subscription_covers_every_topic_read_and_not_px4s_others() -> None:
    """``vehicle_$*`` takes each topic UorbTelemetry reads (a new one outside it would silently never arrive) and
    leaves out PX4's busiest topics the bridge does not read."""
    sub = zenoh.KeyExpr(f"0/{zenoh_vehicle.SUBSCRIPTION}")
    for t in TELEMETRY_TOPICS:
        assert sub.intersects(zenoh.KeyExpr(ZENOH_TOPICS[t.name].key(0))), t.name
    for name in ("/fmu/out/sensor_combined", "/fmu/out/battery_status"):
        assert not sub.intersects(zenoh.KeyExpr(ZENOH_TOPICS[name].key(0)))
