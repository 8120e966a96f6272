"""End to end: ``python -m sitl autopilot --link zenoh`` as a client of a Zenoh router opened here, on a free port,
against a raw eclipse-zenoh client (the router's own session). Every SITL is started by the ``spawn`` fixture and
stopped by its PID. Lockstep runs do not depend on the machine's speed; the real-time ones (rates, command
latency, reconnection) allow for two busy cores. A protocol test: the SITL reports its true state
(``--estimator ideal``), so a level vehicle's odometry quaternion is exactly (1, 0, 0, 0).
"""

from __future__ import annotations

import json
import math
import random
import re
import statistics
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import pytest
import zenoh

from tests.harness.paths import ROOT
from tests.harness.procs import PYTHON, Proc, free_port
from tiltlink.wire.zenoh_names import ZENOH_INPUTS as INPUTS
from tiltlink.wire.zenoh_names import ZENOH_OUTPUTS as OUTPUTS
from tiltlink.wire.zenoh_names import ZENOH_TOPICS as TOPICS
from tiltlink.wire.zenoh_names import decode_attachment, entity_token, node_token

pytestmark = pytest.mark.e2e

SIH = str(ROOT / "configs" / "sih_quadx.toml")
PERIOD = 0.004  # --rate 250
HOVER = 1.0 * 9.81 / (4 * 5.0)
NAN = math.nan


@dataclass
class Rx:
    """One sample the client received."""

    topic: str
    fields: dict[str, Any]
    size: int
    attachment: bytes
    wall: float


class Router:
    """A Zenoh router on 127.0.0.1:``port`` in this process; its session is also the test's client."""

    def __init__(self, port: int, domain: int = 0) -> None:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", '"router"')
        cfg.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
        cfg.insert_json5("scouting/multicast/enabled", "false")
        self.port = port
        self.domain = domain
        self.session = zenoh.open(cfg)
        self.inbox: list[Rx] = []
        self.cond = threading.Condition()
        self.session.declare_subscriber(f"{domain}/fmu/out/**", self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        name = "/" + "/".join(str(sample.key_expr).split("/")[1:4])
        data = sample.payload.to_bytes()
        rx = Rx(name, TOPICS[name].layout.decode(data), len(data),
                sample.attachment.to_bytes() if sample.attachment else b"", time.monotonic())  # fmt: skip
        with self.cond:
            self.inbox.append(rx)
            self.cond.notify_all()

    def put(self, name: str, **fields: Any) -> None:
        topic = TOPICS[name]
        # BLOCK: a lockstep client must not lose set points (a lost one is a period the SITL never simulates)
        self.session.put(topic.key(self.domain), topic.layout.encode(fields),
                         congestion_control=zenoh.CongestionControl.BLOCK)  # fmt: skip

    def wait_for(self, pred: Callable[[Rx], bool], timeout: float = 5.0, start: int = 0) -> Rx | None:
        """The first sample from index ``start`` on that matches (None after ``timeout`` [s])."""
        end = time.monotonic() + timeout
        i = start
        with self.cond:
            while True:
                while i < len(self.inbox):
                    if pred(self.inbox[i]):
                        return self.inbox[i]
                    i += 1
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self.cond.wait(left)

    def last(self, topic: str) -> dict[str, Any]:
        with self.cond:
            return next(rx.fields for rx in reversed(self.inbox) if rx.topic == topic)

    def tokens(self) -> set[str]:
        return {str(r.ok.key_expr) for r in self.session.liveliness().get("@ros2_lv/**", timeout=2.0) if r.ok}

    def close(self) -> None:
        if not self.session.is_closed():
            self.session.close()


class Vehicle:
    """The test's side of one SITL: commands, lockstep flying."""

    def __init__(self, router: Router, proc: Proc, sysid: int = 1) -> None:
        self.r = router
        self.proc = proc
        self.sysid = sysid
        self.ticks = 0
        self.last_ocm_us = -1

    def command(self, cmd: int, *params: float, target: int | None = None, timeout: float = 2.0) -> int | None:
        n = len(self.r.inbox)
        values = {f"param{i + 1}": p for i, p in enumerate(params)}
        self.r.put("/fmu/in/vehicle_command", command=cmd, target_system=self.sysid if target is None else target,
                   target_component=1, source_system=255, source_component=190, from_external=True,
                   **values)  # fmt: skip
        ack = self.r.wait_for(lambda rx: rx.topic == "/fmu/out/vehicle_command_ack" and rx.fields["command"] == cmd,
                              timeout, start=n)  # fmt: skip
        return None if ack is None else int(ack.fields["result"])

    def status(self, pred: Callable[[dict[str, Any]], bool], timeout: float = 3.0) -> dict[str, Any]:
        rx = self.r.wait_for(lambda rx: rx.topic == "/fmu/out/vehicle_status" and pred(rx.fields), timeout)
        assert rx is not None, f"no vehicle_status like that:\n{self.proc.stderr}"
        return rx.fields

    def fly(self, seconds: float, mode: str, *values: Any, ocm: bool = True) -> None:
        """Lockstep: one set point per control period, offboard_control_mode every 10th; in batches of 10, each
        waited for by its vehicle_odometry (one per period)."""
        flag = {"motors": "direct_actuator", "torque": "thrust_and_torque", "rates": "body_rate"}[mode]
        for k in range(round(seconds / PERIOD)):
            if ocm and k % 10 == 0:
                self.r.put("/fmu/in/offboard_control_mode", **{flag: True})
                self.last_ocm_us = round(self.ticks * PERIOD * 1e6)
            self._setpoint(mode, values)
            if k % 10 == 9:
                self._wait_step(mode, values)

    def _setpoint(self, mode: str, values: tuple[Any, ...], count: bool = True) -> None:
        if mode == "motors":
            self.r.put("/fmu/in/actuator_motors", control=[*values[0], *[NAN] * 8])
        elif mode == "torque":
            self.r.put("/fmu/in/vehicle_thrust_setpoint", xyz=(0.0, 0.0, -values[0]))
            self.r.put("/fmu/in/vehicle_torque_setpoint", xyz=values[1])
        else:
            r = values[1]
            self.r.put("/fmu/in/vehicle_rates_setpoint", roll=r[0], pitch=r[1], yaw=r[2],
                       thrust_body=(0.0, 0.0, -values[0]))  # fmt: skip
        self.ticks += count

    def _wait_step(self, mode: str, values: tuple[Any, ...]) -> None:
        goal = round(self.ticks * PERIOD * 1e6) - 1
        for _ in range(5):
            rx = self.r.wait_for(lambda rx: rx.topic == "/fmu/out/vehicle_odometry" and rx.fields["timestamp"] >= goal,
                                 2.0, start=max(0, len(self.r.inbox) - 400))  # fmt: skip
            if rx is not None:
                return
            self._setpoint(mode, values, count=False)  # a sample lost on the way: one more period
        pytest.fail(f"the SITL fell out of lockstep:\n{self.proc.stderr}")

    @property
    def z_up(self) -> float:
        return -float(self.r.last("/fmu/out/vehicle_odometry")["position"][2])


@pytest.fixture
def router() -> Iterator[Router]:
    r = Router(free_port())
    try:
        yield r
    finally:
        r.close()


def start(spawn: Callable[..., Proc], router: Router, *extra: str) -> Proc:
    proc = spawn([PYTHON, "-m", "sitl", "autopilot", "--link", "zenoh", "--config", SIH,
                  "--connect", f"tcp/127.0.0.1:{router.port}", "--retry", "0.2", "--estimator", "ideal",
                  *extra])  # fmt: skip
    m = proc.wait_for(r"(?:listening on|bound to|port)[^0-9]*(?:[\d.]+:)?(\d{2,5})", timeout=20)
    assert int(m.group(1)) == router.port
    wait_for_subscriber(router, proc)
    return proc


def wait_for_subscriber(router: Router, proc: Proc) -> None:
    """Until the router knows the SITL's vehicle_command subscriber (its MS token): a put sent before that is
    routed nowhere, on PX4 as here. Declarations reach the router in order; the tokens come after the
    subscriber."""
    end = time.monotonic() + 10.0
    while not any("/MS/" in t and "%vehicle_command/" in t for t in router.tokens()):
        assert time.monotonic() < end, f"no vehicle_command subscriber token:\n{proc.stderr}"
        time.sleep(0.05)


def test_tokens_rates_and_samples_as_px4(spawn: Callable[..., Proc], router: Router) -> None:
    proc = start(spawn, router)
    assert "port" in proc.stderr_lines[0]  # the ready line is the first one: SitlProcess finds the port there
    time.sleep(0.5)
    tokens = router.tokens()
    ours = {t for t in tokens if "px4_aabbcc00000000000000000000000000" in t}
    zid = next(iter(ours)).split("/")[2]
    expected = {node_token(0, zid, bytes.fromhex("aabbcc" + "00" * 13))}
    gid = bytes.fromhex("aabbcc" + "00" * 13)
    expected |= {entity_token(0, zid, gid, t, "MS") for t in INPUTS}
    expected |= {entity_token(0, zid, gid, t, "MP") for t in OUTPUTS if "angular" not in t.name}
    assert ours == expected
    n0 = len(router.inbox)
    time.sleep(4.0)
    window = [rx for rx in router.inbox[n0:]]
    span = window[-1].wall - window[0].wall
    rates = {name: sum(rx.topic == name for rx in window) / span for name in {rx.topic for rx in window}}
    assert rates["/fmu/out/vehicle_odometry"] == pytest.approx(122, rel=0.2)
    assert rates["/fmu/out/vehicle_attitude"] == pytest.approx(244, rel=0.2)
    assert rates["/fmu/out/vehicle_status"] == pytest.approx(1.9, abs=0.6)
    assert rates["/fmu/out/vehicle_land_detected"] == pytest.approx(1.0, abs=0.5)
    assert "/fmu/out/vehicle_angular_velocity" not in rates
    seqs: dict[str, list[int]] = {}
    for rx in window:
        body = TOPICS[rx.topic].layout.size
        assert 24 <= rx.size - 4 - body <= 31  # PX4's trailing bytes
        att = decode_attachment(rx.attachment)
        assert att.gid == gid and att.time_us == rx.fields["timestamp"]
        seqs.setdefault(rx.topic, []).append(att.sequence)
    for topic, s in seqs.items():
        assert s == list(range(s[0], s[0] + len(s))), topic  # no gaps
    odo = router.last("/fmu/out/vehicle_odometry")
    assert (odo["pose_frame"], odo["velocity_frame"], odo["q"][0]) == (1, 1, pytest.approx(1.0))
    assert odo["timestamp_sample"] == odo["timestamp"] > 4_000_000  # simulated time [us]
    status = router.last("/fmu/out/vehicle_status")
    assert (status["arming_state"], status["nav_state"], status["system_id"], status["component_id"]) == (1, 4, 1, 1)
    assert status["pre_flight_checks_pass"] and not status["failsafe"]
    land = router.last("/fmu/out/vehicle_land_detected")
    assert land["landed"] and land["maybe_landed"] and not land["freefall"]


def test_lockstep_handshake_hover_on_motors_and_offboard_loss(spawn: Callable[..., Proc], router: Router) -> None:
    v = Vehicle(router, start(spawn, router, "--lockstep"))
    assert v.command(176, 1, 6) == 0  # OFFBOARD without a stream, disarmed: accepted
    v.status(lambda s: s["nav_state"] == 14 and not s["pre_flight_checks_pass"])
    assert v.command(400, 1) == 1  # arming without a stream: temporarily rejected
    v.fly(0.5, "motors", [0.0] * 4)
    assert v.command(400, 1) == 0
    v.status(lambda s: s["arming_state"] == 2 and s["nav_state"] == 14)
    v.fly(0.7, "motors", [0.6] * 4)
    v.fly(3.0, "motors", [HOVER] * 4)
    z0 = v.z_up
    v.fly(2.0, "motors", [HOVER] * 4)
    assert z0 > 0.4 and abs(v.z_up - z0) < 0.1
    assert not router.last("/fmu/out/vehicle_land_detected")["landed"]
    # offboard loss: set points keep the clock going, offboard_control_mode stops
    last_ocm = v.last_ocm_us
    v.fly(2.3, "motors", [HOVER] * 4, ocm=False)
    s = v.status(lambda s: s["nav_state"] == 5)
    assert s["failsafe"] and s["arming_state"] == 2 and s["nav_state_user_intention"] == 14
    # COM_OF_LOSS_T 1 s + the 1 s PX4 takes to switch (observed)
    assert (s["nav_state_timestamp"] - last_ocm) / 1e6 == pytest.approx(2.0, abs=0.01)
    assert "Failsafe activated" in proc_text(v.proc)


def proc_text(proc: Proc) -> str:
    time.sleep(0.1)
    return proc.stderr


@pytest.mark.parametrize("mode", ["torque", "rates"])
def test_lockstep_thrust_torque_and_rates_lift_off(spawn: Callable[..., Proc], router: Router, mode: str) -> None:
    v = Vehicle(router, start(spawn, router, "--lockstep", "--angular-velocity"))
    v.fly(0.5, mode, 0.0, (0.0, 0.0, 0.0))
    assert v.command(176, 1, 6) == 0 and v.command(400, 1) == 0
    v.fly(1.0, mode, 0.6, (0.0, 0.0, 0.0))
    assert v.z_up > 0.4
    turn = (0.0, 0.0, 0.05) if mode == "torque" else (0.0, 0.0, 0.5)
    v.fly(0.6, mode, HOVER, turn)
    yaw_rate = router.last("/fmu/out/vehicle_angular_velocity")["xyz"][2]
    assert yaw_rate > 0.1  # FRD: clockwise seen from above
    assert router.last("/fmu/out/vehicle_odometry")["angular_velocity"][2] == pytest.approx(yaw_rate, abs=0.05)


def test_other_system_ids_and_command_latency(spawn: Callable[..., Proc], router: Router) -> None:
    v = Vehicle(router, start(spawn, router, "--sysid", "2"), sysid=2)
    assert "system 2" in v.proc.stderr_lines[0]
    assert v.command(400, 1, target=1, timeout=0.5) is None  # PX4: no ack at all
    assert v.command(400, 1, target=77, timeout=0.5) is None
    latencies = []
    for k in range(20):
        t0 = time.monotonic()
        assert v.command(176, 1, 4, 3, target=0 if k % 2 else 2) == 0  # AUTO.LOITER, broadcast or ours
        latencies.append(time.monotonic() - t0)
    assert statistics.median(latencies) < 0.025 and max(latencies) < 0.2, latencies
    # armed in AUTO.LOITER (landed), OFFBOARD without a set-point stream: refused, as PX4 does
    assert v.command(400, 1) == 0
    assert v.command(176, 1, 6) == 1
    v.status(lambda s: s["arming_state"] == 2 and s["nav_state"] == 4)
    for _ in range(10):
        v.r.put("/fmu/in/offboard_control_mode", body_rate=True)
        time.sleep(0.02)
    assert v.command(176, 1, 6) == 0  # with the stream: accepted
    assert v.command(400, 0) == 0
    s = v.status(lambda s: True)
    assert s["system_id"] == 2
    rx = router.wait_for(lambda rx: rx.topic == "/fmu/out/vehicle_odometry", 2.0, start=len(router.inbox) - 50)
    assert rx is not None and decode_attachment(rx.attachment).gid.hex() == "aabbcc01" + "00" * 12
    assert any("px4_aabbcc01000000000000000000000000" in t for t in router.tokens())


def test_reconnects_after_the_router_restarts(spawn: Callable[..., Proc]) -> None:
    port = free_port()
    proc = spawn([PYTHON, "-m", "sitl", "autopilot", "--link", "zenoh", "--config", SIH,
                  "--connect", f"tcp/127.0.0.1:{port}", "--retry", "0.2", "--estimator", "ideal"])  # fmt: skip
    proc.wait_for("no router at", timeout=20)
    time.sleep(0.5)
    router = Router(port)
    try:
        proc.wait_for(rf"port {port}", timeout=5)
        assert router.wait_for(lambda rx: rx.topic == "/fmu/out/vehicle_odometry", 5.0) is not None
        router.close()
        proc.wait_for("lost the router", timeout=5)
        time.sleep(1.0)
        router = Router(port)
        t_up = time.monotonic()
        rx = router.wait_for(lambda rx: rx.topic == "/fmu/out/vehicle_odometry", 5.0)
        assert rx is not None, proc.stderr
        assert rx.wall - t_up < 2.0  # --retry 0.2
        proc.wait_for("reconnected to the router", timeout=5)
        wait_for_subscriber(router, proc)
        assert sum(1 for t in router.tokens() if "px4_aabbcc" in t) == 1 + len(INPUTS) + len(OUTPUTS) - 1
        v = Vehicle(router, proc)
        assert v.command(176, 1, 6) == 0  # the subscriber is back too
        assert sum("port" in line for line in proc.stderr_lines) == 1  # one ready line
    finally:
        router.close()


def test_garbage_through_the_router_is_survived_and_counted(spawn: Callable[..., Proc], router: Router) -> None:
    proc = start(spawn, router)
    rng = random.Random(11)
    keys = [t.key(0) for t in INPUTS] + ["0/fmu/in/actuator_motors/px4_msgs::msg::dds_::ActuatorMotors_/x"]
    for _ in range(300):
        data = rng.randbytes(rng.randrange(0, 90))
        if rng.random() < 0.5:
            data = b"\x00\x01\x00\x00" + data
        router.session.put(rng.choice(keys), data)
    time.sleep(0.5)  # a burst may fill the router's queue (puts are dropped, not blocked, under congestion)
    assert Vehicle(router, proc).command(176, 1, 4, 3) == 0, proc.stderr  # still answering
    proc.stop()
    summary = next(line for line in proc.stderr_lines if line.startswith("sitl autopilot: counted "))
    counts = [int(n) for n in re.findall(r": (\d+)", summary)]
    assert sum(counts) >= 100, summary
    assert "could not be decoded" in summary and "does not subscribe to" in summary
