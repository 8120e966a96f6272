"""ZenohLink against a small PX4 stand-in in this process (a Zenoh client of the router the link embeds).

The stand-in declares PX4's liveliness tokens (with made-up hashes: the link must read them, not know them),
publishes vehicle_status / vehicle_odometry with PX4's attachment and trailing bytes, answers vehicle_command on
vehicle_command_ack, and records what the link publishes. Free ports are picked at run time.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from typing import Any

import pytest
import zenoh

from tests.harness.paths import ROOT
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, VehicleState
from tiltlink.control.reference import Reference
from tiltlink.link.errors import HeartbeatTimeout, LinkError, OffboardError
from tiltlink.link.zenoh.vehicle import ZenohLink
from tiltlink.wire.uorb import values as v
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, ros_type

pytestmark = pytest.mark.e2e  # real Zenoh sessions and a router: about 2 s per test

SIH = load_config(ROOT / "configs" / "sih_quadx.toml")
ZID = "0123456789abcdef0123456789abcdef"
L = {name: t.layout for name, t in ZENOH_TOPICS.items()}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


_PUBLISHED = ("/fmu/out/vehicle_odometry", "/fmu/out/vehicle_status", "/fmu/out/vehicle_command_ack")
"""What the stand-in publishes (and so declares: an offered topic that never sends is named by the link)."""


def _hash(topic: str) -> str:
    return "RIHS01_" + (topic.encode().hex() * 8)[:64]  # per-build values: the link must read them from tokens


class FakePx4:
    """PX4's Zenoh bridge, reduced to what ZenohLink needs; ``gid_byte`` tells two instances apart."""

    def __init__(self, locator: str, sysid: int = 1, gid_byte: int = 0, omit: tuple[str, ...] = (),
                 refuse_arm: bool = False, silent: tuple[str, ...] = ()) -> None:  # fmt: skip
        c = zenoh.Config()
        c.insert_json5("mode", '"client"')
        c.insert_json5("connect/endpoints", f'["{locator}"]')
        c.insert_json5("scouting/multicast/enabled", "false")
        deadline = time.monotonic() + 5.0
        while True:  # PX4 retries until the router is up
            try:
                self.s = zenoh.open(c)
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        self.sysid, self.refuse_arm = sysid, refuse_arm
        self.gid = bytes((0xAA, 0xBB, 0xCC, gid_byte)) + bytes(12)
        self.arming, self.nav, self.failsafe = 1, 4, False
        self.received: list[tuple[str, bytes]] = []
        self.tokens = []
        self.pubs: dict[str, Any] = {}
        node = f"px4_{self.gid.hex()}"
        for topic, t in ZENOH_TOPICS.items():
            if topic in omit or (topic.startswith("/fmu/out/") and topic not in _PUBLISHED + silent):
                continue
            kind = "MP" if topic.startswith("/fmu/out/") else "MS"
            key = f"0/{topic[1:]}/{ros_type(t.type_name)}/{_hash(topic)}"
            name = topic.replace("/", "%")
            tok = f"@ros2_lv/0/{ZID}/0/11/{kind}/%/%/{node}/{name}/{ros_type(t.type_name)}/{_hash(topic)}/::,7:,:,:,,"
            self.tokens.append(self.s.liveliness().declare_token(tok))
            if kind == "MP":
                self.pubs[topic] = self.s.declare_publisher(key)
            else:
                self.s.declare_subscriber(key, self._on(topic))
        self.seq = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _on(self, topic: str) -> Any:
        def cb(sample: zenoh.Sample) -> None:
            payload = sample.payload.to_bytes()
            self.received.append((topic, payload))
            if topic == "/fmu/in/vehicle_command":
                self._command(L["/fmu/in/vehicle_command"].decode(payload))

        return cb

    def put(self, topic: str, body: bytes) -> None:
        self.seq += 1
        att = struct.pack("<qqB16s", self.seq, int(time.monotonic() * 1e6), 16, self.gid)
        self.pubs[topic].put(body + b"\xee" * 26, attachment=att)  # PX4's trailing bytes

    def _command(self, c: dict[str, Any]) -> None:
        if c["target_system"] not in (self.sysid, 0):
            return  # not ours: PX4 does not answer
        result = 0
        # PX4's VEHICLE_CMD_DO_SET_MODE (176) to main mode 6, VEHICLE_CMD_COMPONENT_ARM_DISARM (400): written out
        # here, not taken from tiltlink.px4.handshake, so this fake PX4 checks the handshake's numbers
        if c["command"] == 176 and int(c["param2"]) == 6:
            self.nav = v.NAV_STATE_OFFBOARD
        elif c["command"] == 400:
            if c["param1"] == 1.0 and self.refuse_arm:
                result = 1
            else:
                self.arming = 2 if c["param1"] == 1.0 else 1
        ack = L["/fmu/out/vehicle_command_ack"].encode(
            {"command": c["command"], "result": result, "target_system": c["source_system"]}
        )
        self.put("/fmu/out/vehicle_command_ack", ack)
        self._status()

    def _status(self) -> None:
        self.put("/fmu/out/vehicle_status", L["/fmu/out/vehicle_status"].encode(
            {"arming_state": self.arming, "nav_state": self.nav, "system_id": self.sysid, "component_id": 1,
             "pre_flight_checks_pass": True, "failsafe": self.failsafe}))  # fmt: skip

    def _run(self) -> None:
        k = 0
        h = math.sqrt(0.5)
        while not self.stop.is_set():
            ts = int(time.monotonic() * 1e6)
            odo = L["/fmu/out/vehicle_odometry"].encode(
                {"timestamp": ts, "timestamp_sample": ts, "pose_frame": 1, "position": [1.0, 2.0, -3.0],
                 "q": [h, 0.0, 0.0, h], "velocity_frame": 1, "velocity": [0.0, 0.0, -0.5],
                 "angular_velocity": [0.1, 0.2, 0.3]})  # fmt: skip
            if "/fmu/out/vehicle_odometry" in self.pubs:
                self.put("/fmu/out/vehicle_odometry", odo)
            if k % 20 == 0 and "/fmu/out/vehicle_status" in self.pubs:
                self._status()
            k += 1
            time.sleep(0.005)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(1.0)
        self.s.close()


@pytest.fixture
def px4() -> Any:
    made: list[FakePx4] = []
    links: list[ZenohLink] = []

    def make(output: str = "rates", **kw: Any) -> tuple[ZenohLink, FakePx4]:
        port = _free_port()
        link = ZenohLink(output, SIH.geometry, f"zenoh:tcp/127.0.0.1:{port}", control_rate=100.0)
        links.append(link)
        opened: dict[str, Any] = {}
        t = threading.Thread(target=lambda: opened.update(line=_open(link)), daemon=True)
        t.start()  # the link embeds the router; PX4 connects to it
        fake = FakePx4(f"tcp/127.0.0.1:{port}", **kw)
        made.append(fake)
        t.join(10.0)
        if isinstance(opened.get("line"), Exception):
            raise opened["line"]
        return link, fake

    yield make
    for f in made:
        f.close()
    for link in links:
        link.close()


def _open(link: ZenohLink) -> Any:
    try:
        return link.open(3.0)
    except Exception as exc:  # handed to the test thread
        return exc


def _pump(link: ZenohLink, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        link.poll(0.01)


def test_discovers_keys_from_tokens_decodes_telemetry_and_embeds_the_router(px4: Any) -> None:
    link, fake = px4()
    assert link.router  # nothing answered at the locator: this process is the router
    ep = link.endpoints["/fmu/in/vehicle_rates_setpoint"]
    assert ep.type_hash == _hash("/fmu/in/vehicle_rates_setpoint") and ep.kind == "MS" and ep.zid == ZID
    _pump(link, 0.2)
    tel = link.telemetry
    h = math.sqrt(0.5)
    assert tel.p == pytest.approx((1.0, -2.0, 3.0)) and tel.v == pytest.approx((0.0, 0.0, 0.5))
    assert tel.q == pytest.approx((h, 0.0, 0.0, -h)) and tel.w == pytest.approx((0.1, -0.2, -0.3))
    assert tel.problem(time.monotonic()) is None and link.gid == fake.gid
    assert link.rates(min_count=5)["/fmu/out/vehicle_odometry"] > 50


def test_setpoints_on_the_wire_are_pxs_layout_with_offboard_control_mode(px4: Any) -> None:
    link, fake = px4("torque-thrust")
    ctl = Controller(SIH)
    out = ctl.step(VehicleState(0.0, (0.0, 0.0, 1.0), (0.0,) * 3, (1.0, 0.0, 0.0, 0.0), (0.0,) * 3),
                   Reference((0.5, 0.0, 1.0)))  # fmt: skip
    cmds = link.encoder.commands(out)
    for k in range(4):
        link.send_setpoint(cmds, 1000 + k, True)
        time.sleep(link.pacer.spacing)  # one per cycle: closer ones are paced, the newest only
    time.sleep(0.2)
    got = {t: p for t, p in fake.received}
    ocm = L["/fmu/in/offboard_control_mode"].decode(got["/fmu/in/offboard_control_mode"])
    assert ocm["thrust_and_torque"] and not ocm["direct_actuator"] and not ocm["body_rate"]
    torque = L["/fmu/in/vehicle_torque_setpoint"].decode(got["/fmu/in/vehicle_torque_setpoint"])["xyz"]
    thrust = L["/fmu/in/vehicle_thrust_setpoint"].decode(got["/fmu/in/vehicle_thrust_setpoint"])["xyz"]
    # PX4's units for SIH quad-x: 2.828 N m roll/pitch, 0.4 N m yaw, 20 N thrust; FRD
    assert torque == pytest.approx([out.tau[0] / 2.8284271, -out.tau[1] / 2.8284271, -out.tau[2] / 0.4], abs=1e-6)
    assert thrust == pytest.approx([0.0, 0.0, -out.f / 20.0], abs=1e-6)
    n_ocm = sum(t == "/fmu/in/offboard_control_mode" for t, _ in fake.received)
    assert n_ocm == 2  # at 100 Hz control: with every 2nd set point (50 Hz), never without set points


def test_motors_go_with_the_collective_thrust_for_pxs_land_detector(px4: Any) -> None:
    link, fake = px4("motors")
    cmds = (0.5, 0.5, 0.5, 0.5)
    for k in range(4):
        link.send_setpoint(cmds, 1000 + k, True)
        time.sleep(link.pacer.spacing)
    time.sleep(0.2)
    topics = [t for t, _ in fake.received if t != "/fmu/in/offboard_control_mode"]
    # one vehicle_thrust_setpoint with each actuator_motors: 4 set points, 8 samples
    assert sorted(topics) == ["/fmu/in/actuator_motors"] * 4 + ["/fmu/in/vehicle_thrust_setpoint"] * 4
    got = {t: p for t, p in fake.received}
    fac = SIH.geometry.thrust_model_factor
    thrust = L["/fmu/in/vehicle_thrust_setpoint"].decode(got["/fmu/in/vehicle_thrust_setpoint"])
    assert thrust["xyz"] == pytest.approx([0.0, 0.0, -(fac * 0.25 + (1 - fac) * 0.5)], abs=1e-6)
    assert thrust["timestamp_sample"] == 1003
    ocm = L["/fmu/in/offboard_control_mode"].decode(got["/fmu/in/offboard_control_mode"])
    assert ocm["direct_actuator"] and not ocm["thrust_and_torque"]


def test_handshake_through_vehicle_command_and_ack(px4: Any) -> None:
    link, fake = px4("motors")

    def tick(timeout: float) -> None:  # as the bridge's: poll and keep streaming (PX4 wants the stream first)
        link.poll(timeout)
        link.send_setpoint(link.encoder.idle(), 0, False)

    link.start_offboard(tick)
    link.arm(tick)
    assert link.offboard and link.armed and "OFFBOARD" in link.mode
    cmds = [L["/fmu/in/vehicle_command"].decode(p) for t, p in fake.received if t == "/fmu/in/vehicle_command"]
    assert [(c["command"], c["param1"], c["param2"]) for c in cmds] == [(176, 1.0, 6.0), (400, 1.0, 0.0)]
    assert all(c["from_external"] and c["target_system"] == 1 for c in cmds)


def test_a_refused_arm_is_a_handshake_error_naming_the_result(px4: Any) -> None:
    link, _ = px4(refuse_arm=True)
    with pytest.raises(OffboardError) as info:
        link.arm(link.poll)
    assert info.value.result == "COMMAND_DENIED" and "TEMPORARILY_REJECTED" in str(info.value)


def test_a_second_vehicle_on_the_domain_is_ignored_and_counted(px4: Any) -> None:
    link, fake = px4()
    other = FakePx4(link.locator, sysid=2, gid_byte=1)
    try:
        time.sleep(0.3)
        _pump(link, 0.3)
        assert link.ignored > 10 and link.telemetry.status.system_id == 1 and link.gid == fake.gid
    finally:
        other.close()


def test_a_missing_topic_is_named(px4: Any) -> None:
    with pytest.raises(LinkError, match="does not offer /fmu/in/actuator_motors"):
        px4("motors", omit=("/fmu/in/actuator_motors",))


def test_an_offered_topic_that_never_sends_is_named_not_waited_on(px4: Any) -> None:
    """vehicle_attitude and vehicle_local_position declared, never sent: open() waits about SOURCE_WAIT_S for
    them, flies from vehicle_odometry and names both."""
    quiet = ("/fmu/out/vehicle_attitude", "/fmu/out/vehicle_local_position")
    link, _ = px4(silent=quiet)
    assert link.watch.silent == list(quiet)
    assert link.watch.sources is not None
    assert (
        link.watch.sources.line() == "attitude: vehicle_odometry, rates: vehicle_odometry, position: vehicle_odometry"
    )
    warnings = link.request_telemetry(100.0, lambda timeout: None)
    assert all(any(t in w and "sent no sample" in w for w in warnings) for t in quiet), warnings


def test_no_px4_is_a_clear_error() -> None:
    port = _free_port()
    link = ZenohLink("rates", SIH.geometry, f"zenoh:tcp/127.0.0.1:{port}")
    with pytest.raises(HeartbeatTimeout, match=r"no PX4 on zenoh:tcp/127\.0\.0\.1.*ZENOH_ENABLE"):
        link.open(0.5)
    link.close()


def test_no_router_and_no_embedding_is_a_clear_error() -> None:
    port = _free_port()
    link = ZenohLink("rates", SIH.geometry, f"zenoh:tcp/127.0.0.1:{port}", embed_router=False)
    with pytest.raises(LinkError, match=r"no Zenoh router answers.*--no-router"):
        link.open(0.5)


def _bridge_over(link: ZenohLink, **kw: Any) -> Any:
    from tiltlink.bridge import Bridge, BridgeOptions
    from tiltlink.control.mission import Mission
    from tiltlink.control.scenarios import make_scenario

    # the stand-in publishes from a thread of this process: under load its samples can come 0.2 s apart, and
    # these tests are about the handshake and the vehicle watch, not about staleness
    link.telemetry.max_age = 1.0
    opts = BridgeOptions(output=link.output, connect=link.url, rate=100.0, lockstep=False, prestream=0.2, **kw)
    mission = Mission(make_scenario("hover", duration=1.0), takeoff=0.3, settle=0.1, land=0.3)
    said: list[str] = []
    bridge = Bridge(opts, lambda: link, Controller(SIH), mission, say=said.append)
    return bridge, said


@pytest.mark.parametrize("failsafe", [False, True])
def test_px4_leaving_offboard_ends_the_flight_with_its_reason(px4: Any, failsafe: bool) -> None:
    """A mode switch (no failsafe): a handshake error naming the mode. PX4's failsafe while our set points still go
    out: they no longer reach it (a stalled path), a lost peer."""
    from tiltlink.bridge import EXIT_HANDSHAKE, EXIT_PEER_LOST, BridgeError

    link, fake = px4("motors")
    link.close()  # the bridge opens it again (the fixture's open only proved the stand-in is up)
    bridge, _ = _bridge_over(link)

    def leave() -> None:
        while bridge.stage != "flying":
            time.sleep(0.01)
        time.sleep(0.3)
        fake.nav = v.NAV_STATE_AUTO_RTL  # PX4's offboard-loss fallback, or a pilot's switch to RTL
        fake.failsafe = failsafe
        fake._status()

    threading.Thread(target=leave, daemon=True).start()
    with pytest.raises(BridgeError) as info:
        bridge.run()
    if failsafe:
        assert info.value.code == EXIT_PEER_LOST, str(info.value)
        assert "offboard-loss failsafe (nav_state 5 AUTO.RTL, failsafe)" in str(info.value), str(info.value)
        assert "stalled" in str(info.value)
    else:
        assert info.value.code == EXIT_HANDSHAKE
        assert "left OFFBOARD (nav_state 5 AUTO.RTL)" in str(info.value), str(info.value)


def test_a_refused_arm_ends_the_flight_as_a_handshake_error(px4: Any) -> None:
    from tiltlink.bridge import EXIT_HANDSHAKE, BridgeError

    link, _ = px4(refuse_arm=True)
    link.close()
    bridge, _ = _bridge_over(link)
    with pytest.raises(BridgeError) as info:
        bridge.run()
    assert info.value.code == EXIT_HANDSHAKE and "COMMAND_DENIED" in str(info.value)
    assert "TEMPORARILY_REJECTED" in str(info.value)
