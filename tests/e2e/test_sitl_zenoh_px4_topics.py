"""End to end: the SITL's Zenoh role offers the topics of PX4 main's default Zenoh list beyond what tiltlink reads
(vehicle_local_position, sensor_combined, battery_status, mode_completed both ways), as a px4_ros_com-style node
sees them: a Zenoh client of a router, subscribing by the exact keys its px4_msgs build computes (PX4's RIHS01
hashes), decoding with PX4's layouts. Rates are only checked as "at least N samples in T s", with wide margins
for a loaded machine. The router runs in this process on a free port; the SITL is stopped by its PID.
"""

from __future__ import annotations

import collections
import json
import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from tests.harness.paths import ROOT
from tests.harness.procs import PYTHON, Proc, free_port
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, parse_token

pytestmark = pytest.mark.e2e

SIH = str(ROOT / "configs" / "sih_quadx.toml")
RATES = {  # [Hz] PX4 main over Zenoh (SIH, disarmed)
    "/fmu/out/vehicle_local_position": 122.0,
    "/fmu/out/sensor_combined": 244.0,
    "/fmu/out/battery_status": 97.0,
}
WINDOW = 3.0  # [s]


def _session(mode: str, port: int) -> zenoh.Session:
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    c.insert_json5(
        "listen/endpoints" if mode == "router" else "connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"])
    )
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


class Node:
    """A px4_ros_com-style client: subscribes to each topic's exact key, keeps the decoded samples."""

    def __init__(self, port: int, topics: list[str]) -> None:
        self.session = _session("client", port)
        self.lock = threading.Lock()
        self.samples: dict[str, list[dict[str, Any]]] = collections.defaultdict(list)
        self.undecodable = 0
        self._subs = [self.session.declare_subscriber(ZENOH_TOPICS[t].key(0), self._on(t)) for t in topics]

    def _on(self, topic: str) -> Callable[[zenoh.Sample], None]:
        layout = ZENOH_TOPICS[topic].layout

        def cb(sample: zenoh.Sample) -> None:
            try:
                fields = layout.decode(sample.payload.to_bytes())
            except Exception:
                self.undecodable += 1
                return
            with self.lock:
                self.samples[topic].append(fields)

        return cb

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.samples[topic])

    def last(self, topic: str) -> dict[str, Any]:
        with self.lock:
            return self.samples[topic][-1]

    def tokens(self) -> list[Any]:
        return [e for r in self.session.liveliness().get("@ros2_lv/**", timeout=2.0)
                if r.ok and (e := parse_token(str(r.ok.key_expr))) is not None]  # fmt: skip


@pytest.fixture
def px4(spawn: Callable[..., Proc]) -> Iterator[tuple[Node, Proc]]:
    port = free_port()
    router = _session("router", port)
    node = Node(port, [*RATES, "/fmu/out/mode_completed"])
    try:
        proc = spawn([PYTHON, "-m", "sitl", "autopilot", "--link", "zenoh", "--config", SIH,
                      "--connect", f"tcp/127.0.0.1:{port}", "--retry", "0.2"])  # fmt: skip
        proc.wait_for(r"zenoh: client of the router", timeout=20)
        yield node, proc
    finally:
        node.session.close()
        router.close()


def test_px4s_other_topics_arrive_at_about_their_rates_with_decodable_bodies(px4: tuple[Node, Proc]) -> None:
    node, proc = px4
    time.sleep(0.5)
    start = {t: node.count(t) for t in RATES}
    time.sleep(WINDOW)
    got = {t: node.count(t) - start[t] for t in RATES}
    for topic, hz in RATES.items():
        assert got[topic] >= 0.3 * hz * WINDOW, (got, proc.stderr)
    assert node.undecodable == 0
    lp = node.last("/fmu/out/vehicle_local_position")
    assert lp["xy_valid"] and lp["z_valid"] and lp["v_xy_valid"] and lp["v_z_valid"]
    assert abs(lp["z"]) < 0.05 and lp["timestamp_sample"] > 0  # on the ground at the origin (NED)
    imu = node.last("/fmu/out/sensor_combined")
    assert imu["accelerometer_m_s2"][2] == pytest.approx(-9.81, abs=0.1)  # at rest: specific force up = -z FRD
    assert max(abs(x) for x in imu["gyro_rad"]) < 0.01 and imu["gyro_integral_dt"] > 0
    bat = node.last("/fmu/out/battery_status")
    assert bat["connected"] and bat["voltage_v"] == pytest.approx(16.2, abs=0.1) and bat["remaining"] > 0.99
    assert bat["cell_count"] == 4 and math.isnan(bat["time_remaining_s"])


def test_mode_completed_is_offered_both_ways_and_what_comes_in_goes_out(px4: tuple[Node, Proc]) -> None:
    """As on PX4, /fmu/in and /fmu/out/mode_completed are one uORB topic: an external mode's completion sent in
    comes back out (PX4 stamps it anew)."""
    node, proc = px4
    end = time.monotonic() + 10.0
    while True:
        eps = {(e.kind, e.topic): e for e in node.tokens()}
        if ("MS", "/fmu/in/mode_completed") in eps and ("MP", "/fmu/out/mode_completed") in eps:
            break
        assert time.monotonic() < end, f"no mode_completed tokens: {sorted(eps)}\n{proc.stderr}"
        time.sleep(0.1)
    key = eps[("MS", "/fmu/in/mode_completed")].key
    assert key == ZENOH_TOPICS["/fmu/in/mode_completed"].key(0)
    layout = ZENOH_TOPICS["/fmu/in/mode_completed"].layout
    for _ in range(20):  # until the route is up
        node.session.put(key, layout.encode({"timestamp": 1, "result": 3, "nav_state": 18}))
        if node.count("/fmu/out/mode_completed"):
            break
        time.sleep(0.1)
    back = node.last("/fmu/out/mode_completed")
    assert (back["result"], back["nav_state"]) == (3, 18) and back["timestamp"] != 1
