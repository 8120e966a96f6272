"""XrceLink without sockets: its agent against the SITL's PX4 client (sitl.xrce.client, pure) in this process, with
a simulated clock, and its bodies against the ones PX4 main sent and accepted (tests/xrce_golden.py).

The client is the SITL's, built independently on the same wire codec; the golden datagrams are PX4's own, so the
layouts and packing are checked against PX4, the session handling against a client that behaves as PX4's.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from sitl.xrce.client import Phase, XrceClient
from sitl.xrce.entities import plan
from tests.harness import xrce_golden as golden
from tests.harness.paths import ROOT
from tests.harness.rx_stamps import once_stamping_is_on
from tiltlink.control.config import load_config
from tiltlink.link.errors import BadAddress
from tiltlink.link.uorb_commands import vehicle_command_fields
from tiltlink.link.uorb_setpoints import UorbSetpoints, collective_thrust
from tiltlink.link.uorb_telemetry import UorbTelemetry
from tiltlink.link.xrce.endpoint import parse_url
from tiltlink.link.xrce.topics import TopicError, TopicMap, resolve
from tiltlink.link.xrce.vehicle import XrceLink
from tiltlink.wire import uorb
from tiltlink.wire.uorb.topics import TOPICS
from tiltlink.wire.xrce import decode_message, decode_payload
from tiltlink.wire.xrce.data_payloads import Data, WriteData

SIH = load_config(ROOT / "configs" / "sih_quadx.toml")
PX4 = ("127.0.0.1", 40001)
MAIN = {name: uorb.layout(t.message, "main") for name, t in TOPICS.items()}


class Pair:
    """An XrceLink's agent and the SITL's PX4 client passing datagrams in memory, on a simulated clock."""

    def __init__(self, output: str = "motors", version: str = "main", instance: int = 0, **link: Any) -> None:
        self.link = XrceLink(output, SIH.geometry, "xrce:udp:127.0.0.1:8888", **link)
        self.to_px4: list[bytes] = []
        self.link.agent.send = lambda datagrams, addr: self.to_px4.extend(datagrams)  # type: ignore[method-assign]
        self.got: list[tuple[str, dict[str, Any]]] = []
        self.client = XrceClient(plan(version, instance), lambda t, f: self.got.append((t, f)), client_key=instance + 1,
                                 converged_samples=3, report=lambda s: None)  # fmt: skip
        self.t = 100.0
        self.deliver = True

    def exchange(self, datagrams: list[bytes], addr: tuple[str, int] = PX4) -> None:
        for _ in range(50):
            if not datagrams and not self.to_px4:
                return
            for d in datagrams:
                self.link.take_samples(self.link.agent.handle(d, addr))
            replies, self.to_px4 = self.to_px4, []
            datagrams = []
            if self.deliver:
                for r in replies:
                    datagrams += self.client.receive(r, self.t, int(self.t * 1e9))

    def run(self, seconds: float, step: float = 0.005) -> None:
        for _ in range(round(seconds / step)):
            self.t += step
            self.exchange(self.client.poll(self.t, int(self.t * 1e9)))

    def connect(self) -> None:
        for _ in range(200):
            self.run(0.05)
            if self.client.phase is Phase.RUNNING:
                return
        pytest.fail(f"the client did not reach RUNNING: {self.client.phase} {self.client.counters}")

    def publish(self, topic: str, **fields: Any) -> None:
        layout = self.client.plan.writer(topic).layout  # type: ignore[union-attr]
        self.exchange(self.client.publish(topic, {**layout.defaults(), **fields}, self.t))


def _status(system_id: int = 1, **kw: Any) -> dict[str, Any]:
    return {"timestamp": 5_000_000, "system_id": system_id, "arming_state": 1, "nav_state": 4,
            "pre_flight_checks_pass": True, **kw}  # fmt: skip


def _odometry(t_us: int) -> dict[str, Any]:
    return {"timestamp": t_us, "timestamp_sample": t_us, "pose_frame": 1, "position": (1.0, 2.0, -3.0),
            "q": (1.0, 0.0, 0.0, 0.0), "velocity_frame": 1, "velocity": (0.1, 0.0, 0.0),
            "angular_velocity": (0.0, 0.0, 0.5)}  # fmt: skip


def test_px4_main_session_topics_by_name_telemetry_decoded() -> None:
    pair = Pair(instance=3)
    pair.connect()
    agent = pair.link.agent
    assert agent.resolved is None  # chosen at the first sample, when every entity exists
    pair.publish("/fmu/out/vehicle_status", **_status())
    assert agent.resolved is not None and agent.resolved.px4_version == "main"
    assert agent.topics.namespace == "px4_3" and agent.topics.service
    assert agent.topics.dds["/fmu/out/vehicle_status"] == "rt/px4_3/fmu/out/vehicle_status_v2"
    pair.publish("/fmu/out/vehicle_odometry", **_odometry(6_000_000))
    tel = pair.link.telemetry
    assert tel.status.system_id == 1 and tel.status.pre_flight_checks_pass and not pair.link.armed
    assert tel.p == pytest.approx((1.0, -2.0, 3.0)) and tel.v == pytest.approx((0.1, 0.0, 0.0), abs=1e-6)
    assert tel.w == pytest.approx((0.0, 0.0, -0.5))  # FRD -> FLU
    assert tel.t_att == pytest.approx(6.0, abs=1e-3)  # PX4's clock: the agent answered time sync with it
    assert pair.link.ignored == 0 and agent.bad == 0


@pytest.mark.parametrize("version", uorb.PX4_VERSIONS)
def test_layouts_follow_what_each_px4_version_announces(version: str) -> None:
    pair = Pair(version=version, instance=1)
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    resolved = pair.link.agent.resolved
    assert resolved is not None and version in resolved.candidates
    for topic, layout in resolved.layouts.items():
        assert layout == uorb.layout(TOPICS[topic].message, version), topic
    assert pair.link.telemetry.status.system_id == 1  # vehicle_status decoded with its version's layout


@pytest.mark.parametrize("output", ["motors", "torque-thrust", "rates"])
def test_setpoints_reach_pxs_readers_with_timestamp_zero(output: str) -> None:
    pair = Pair(output, version="v1.15")
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    cmds = (0.5, 0.6, 0.7, 0.4) if output == "motors" else (0.1, -0.2, 0.05, 0.45)
    pair.link.send_setpoint(cmds, 1234567, True)
    pair.exchange([])
    got = dict(pair.got)
    ocm = got["/fmu/in/offboard_control_mode"]
    assert ocm["timestamp"] == 0
    assert (ocm["direct_actuator"], ocm["thrust_and_torque"], ocm["body_rate"]) == (
        output == "motors", output == "torque-thrust", output == "rates")  # fmt: skip
    if output == "motors":
        m, th = got["/fmu/in/actuator_motors"], got["/fmu/in/vehicle_thrust_setpoint"]
        assert m["control"][:4] == pytest.approx(cmds) and all(math.isnan(c) for c in m["control"][4:])
        assert (m["timestamp"], m["timestamp_sample"]) == (0, 1234567)
        hint = collective_thrust(cmds, SIH.geometry.thrust_model_factor)
        assert th["xyz"] == pytest.approx((0.0, 0.0, -hint)) and 0.4 < hint < 0.7
    elif output == "torque-thrust":
        assert got["/fmu/in/vehicle_torque_setpoint"]["xyz"] == pytest.approx(cmds[:3])
        assert got["/fmu/in/vehicle_thrust_setpoint"]["xyz"] == pytest.approx((0.0, 0.0, -0.45))
    else:
        r = got["/fmu/in/vehicle_rates_setpoint"]
        assert (r["roll"], r["pitch"], r["yaw"]) == pytest.approx(cmds[:3]) and r["thrust_body"][2] == pytest.approx(
            -0.45
        )


def test_motors_without_the_thrust_hint_send_no_thrust_setpoint() -> None:
    pair = Pair("motors", thrust_hint=False)
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    pair.link.send_setpoint((0.5,) * 4, 1, True)
    pair.exchange([])
    assert sorted(t for t, _ in pair.got) == ["/fmu/in/actuator_motors", "/fmu/in/offboard_control_mode"]


def test_the_handshake_commands_are_pxs_vehicle_command_and_acks_come_back() -> None:
    pair = Pair(version="v1.14")
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    pair.link._publish_command(vehicle_command_fields(176, (1.0, 6.0), 1, 0))
    pair.exchange([])
    cmd = dict(pair.got)["/fmu/in/vehicle_command"]
    assert (cmd["command"], cmd["param1"], cmd["param2"], cmd["source_system"], cmd["from_external"]) == (
        176, 1.0, 6.0, 255, True)  # fmt: skip
    pair.publish("/fmu/out/vehicle_command_ack", command=176, result=0, target_system=255)
    assert pair.link.telemetry.acks == {176: 0}


def test_a_second_client_is_ignored_and_counted_garbage_is_counted() -> None:
    pair = Pair()
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    other = XrceClient(plan("main", 1), lambda t, f: None, client_key=2, converged_samples=3, report=lambda s: None)
    for k in range(3):
        for d in other.poll(200.0 + 2.5 * k, 0):
            pair.link.agent.handle(d, ("127.0.0.1", 40002))
    pair.link.agent.handle(other._create_client(300.0), ("127.0.0.1", 40002))
    for junk in (b"", b"\x81", bytes(range(40)), golden.WRITE_STATUS[:30], b"\xff" * 600):
        pair.link.agent.handle(junk, PX4)
    assert pair.link.ignored >= 1 and pair.link.agent.bad >= 3
    pair.publish("/fmu/out/vehicle_odometry", **_odometry(7_000_000))
    assert pair.link.telemetry.t_att == pytest.approx(7.0, abs=1e-3)  # the first session goes on


def test_a_body_shorter_than_the_layout_is_refused() -> None:
    pair = Pair()
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    layout = pair.link.agent.resolved.layouts["/fmu/out/vehicle_odometry"]  # type: ignore[union-attr]
    n = pair.link.take_samples([("/fmu/out/vehicle_odometry", layout, bytes(layout.size - 1))])
    assert n == 0 and pair.link.bad == 1


def test_px4_recreating_its_session_after_silence_is_taken_up() -> None:
    pair = Pair()
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    pair.deliver = False  # the agent's answers are lost: PX4 gives up after four unanswered pings
    pair.run(7.0, step=0.05)
    assert pair.client.phase is not Phase.RUNNING
    pair.deliver = True
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status(nav_state=14))
    assert pair.link.agent.sessions == 2 and pair.link.offboard
    texts = [t for _, t in pair.link.status_texts()]
    assert any("deleted its uXRCE-DDS session" in t for t in texts) and any("new uXRCE-DDS" in t for t in texts)
    pair.got.clear()
    pair.link.send_setpoint((0.5,) * 4, 1, True)
    pair.exchange([])
    assert "/fmu/in/actuator_motors" in dict(pair.got)  # routed by the new session's READ_DATA


def _topic_map(**versions: int) -> TopicMap:
    m = TopicMap()
    for base, version in versions.items():
        direction = "in" if base in ("offboard_control_mode", "vehicle_command") else "out"
        m.add_topic(f"rt/fmu/{direction}/{base}" + (f"_v{version}" if version else ""))
    return m


def test_an_unknown_combination_is_refused_naming_the_topic() -> None:
    with pytest.raises(TopicError, match=r"rt/fmu/out/vehicle_status_v2 .*VehicleStatus version 2.*--px4-version"):
        resolve(_topic_map(vehicle_status=2, vehicle_local_position=0), TOPICS)
    with pytest.raises(TopicError, match=r"rt/fmu/out/vehicle_status_v9: VehicleStatus version 9 is not carried"):
        resolve(_topic_map(vehicle_status=9), TOPICS)
    later = resolve(_topic_map(vehicle_status=3, vehicle_local_position=1), TOPICS)  # main after the snapshot
    assert later.layouts["/fmu/out/vehicle_status"] == uorb.layout_for_version("VehicleStatus", 3)
    forced = resolve(_topic_map(vehicle_status=0, offboard_control_mode=0), TOPICS, px4_version="v1.14")
    assert forced.layouts["/fmu/in/offboard_control_mode"] == uorb.layout("OffboardControlMode", "v1.14")


def _body(datagram: bytes) -> bytes:
    payload = decode_payload(decode_message(datagram).submessages[0])
    assert isinstance(payload, WriteData | Data)
    return payload.body


def test_bodies_are_the_ones_px4_main_accepted() -> None:
    sp = UorbSetpoints("motors", MAIN, SIH.geometry.thrust_model_factor, thrust_hint=False, stamp=False)
    motors = _body(golden.DATA_MOTORS)
    ts = int.from_bytes(motors[8:16], "little")
    assert sp.offboard_control_mode(ts) == _body(golden.DATA_OFFBOARD_MODE)
    assert sp.samples((0.0, 0.0, 0.0, 0.0), ts) == (("/fmu/in/actuator_motors", motors),)
    tt = UorbSetpoints("torque-thrust", MAIN, 0.0, stamp=False)
    ts = int.from_bytes(_body(golden.DATA_THRUST)[8:16], "little")
    assert tt.samples((0.0, 0.0, 0.0, 0.0), ts) == (
        ("/fmu/in/vehicle_thrust_setpoint", _body(golden.DATA_THRUST)),
        ("/fmu/in/vehicle_torque_setpoint", _body(golden.DATA_TORQUE)),
    )
    command = MAIN["/fmu/in/vehicle_command"].pack_body(*vehicle_command_fields(176, (1.0, 6.0), 4, 0))
    assert command == _body(golden.DATA_COMMAND_176)


def test_pxs_telemetry_bodies_decode() -> None:
    tel = UorbTelemetry()
    assert tel.take("/fmu/out/vehicle_status", MAIN["/fmu/out/vehicle_status"], _body(golden.WRITE_STATUS), 1.0, 4)
    assert tel.status.system_id == 4 and tel.status.pre_flight_checks_pass
    tel.take("/fmu/out/vehicle_odometry", MAIN["/fmu/out/vehicle_odometry"], _body(golden.WRITE_ODOMETRY), 1.0, 4)
    assert tel.have_attitude and tel.have_position and sum(x * x for x in tel.q) == pytest.approx(1.0, abs=1e-5)
    ack = _body(golden.WRITE_COMMAND_ACK)
    assert not tel.take("/fmu/out/vehicle_command_ack", MAIN["/fmu/out/vehicle_command_ack"], ack, 1.0, 4)  # to 1


def test_connection_strings() -> None:
    assert parse_url("xrce:udp:0.0.0.0:8888") == ("0.0.0.0", 8888)
    assert parse_url("xrce:") == ("0.0.0.0", 8888) and parse_url("xrce:udp:9999") == ("0.0.0.0", 9999)
    for bad in ("xrce:tcp:1.2.3.4:5", "xrce:udp:host:0", "xrce:udp:host:x"):
        with pytest.raises(BadAddress):
            parse_url(bad)


def test_the_rates_hold_is_sent_as_zero_body_rates_with_its_thrust_over_the_uorb_links() -> None:
    """No attitude set point over Zenoh / uXRCE-DDS: the level hold's first four numbers go out (zero rates)."""
    sp = UorbSetpoints("rates", MAIN, 0.0, stamp=False)
    hold = (0.0, 0.0, 0.0, 0.45, math.cos(0.3), 0.0, 0.0, -math.sin(0.3))
    assert sp.samples(hold, 123) == sp.samples((0.0, 0.0, 0.0, 0.45), 123)


def test_a_drain_takes_every_datagram_in_order_with_its_kernel_arrival_time() -> None:
    """The real-time drain over UDP: PX4's datagrams read after the sleep keep the time they arrived (the
    kernel's receive stamp), not the time they were read (``GAP`` later)."""
    import socket
    import time

    gap, margin = 0.03, 0.005
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx.bind(("127.0.0.1", 0))
    px4 = tx.getsockname()

    class UdpPair(Pair):
        def exchange(self, datagrams: list[bytes], addr: tuple[str, int] = px4) -> None:
            super().exchange(datagrams, px4)

    pair = UdpPair()
    agent = pair.link.agent
    try:
        pair.connect()
        pair.publish("/fmu/out/vehicle_status", **_status())
        agent.bind()
        assert agent.rx_stamped and agent.sock is not None
        layout = pair.client.plan.writer("/fmu/out/vehicle_odometry").layout  # type: ignore[union-attr]
        warm = {**layout.defaults(), **_odometry(5_990_000)}
        to = agent.sock.getsockname()
        once_stamping_is_on(
            lambda: [tx.sendto(d, to) for d in pair.client.publish("/fmu/out/vehicle_odometry", warm, pair.t)],
            lambda: agent.drain([]),
        )
        sent: list[tuple[float, float]] = []
        for k in range(4):
            for d in pair.client.publish(
                "/fmu/out/vehicle_odometry", {**layout.defaults(), **_odometry(6_000_000 + 10_000 * k)}, pair.t
            ):
                before = time.monotonic()
                tx.sendto(d, agent.sock.getsockname())
                sent.append((before, time.monotonic()))
            time.sleep(gap)
        arrivals: list[float] = []
        samples = agent.drain(arrivals)
        assert [s[0] for s in samples] == ["/fmu/out/vehicle_odometry"] * 4
        assert len(sent) == 4
        for (before, after), t in zip(sent, arrivals, strict=True):
            assert before - margin <= t <= after + margin
        tel = pair.link.telemetry
        assert pair.link.take_samples(samples, arrivals) == 4
        assert tel.t_att == pytest.approx(6.03, abs=1e-3)  # all taken, in order: the last one is the newest
        assert tel.arr_att == arrivals[-1] and agent.last_alive == arrivals[-1]
    finally:
        tx.close()
        agent.close()


def test_attitude_and_local_position_are_taken_when_newer_than_the_odometry() -> None:
    """vehicle_odometry first; a newer vehicle_attitude replaces its attitude, an older one is dropped; a newer
    vehicle_local_position replaces its position only when every part is valid; vehicle_land_detected is read."""
    pair = Pair()
    pair.connect()
    pair.publish("/fmu/out/vehicle_status", **_status())
    pair.publish("/fmu/out/vehicle_odometry", **_odometry(6_000_000))
    tel = pair.link.telemetry
    level = tel.q
    yawed = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))  # 90 deg of yaw, NED
    pair.publish("/fmu/out/vehicle_attitude", timestamp=6_010_000, timestamp_sample=6_010_000, q=yawed)
    assert tel.t_att == pytest.approx(6.01, abs=1e-4) and tel.q != pytest.approx(level)
    turned = tel.q
    pair.publish("/fmu/out/vehicle_attitude", timestamp=6_020_000, timestamp_sample=6_005_000, q=(1.0, 0.0, 0.0, 0.0))
    assert tel.t_att == pytest.approx(6.01, abs=1e-4) and tel.q == pytest.approx(turned)
    where = {"x": 4.0, "y": 5.0, "z": -6.0, "vx": 0.0, "vy": 0.0, "vz": 0.0}
    valid = {"xy_valid": True, "z_valid": True, "v_xy_valid": True, "v_z_valid": True}
    pair.publish("/fmu/out/vehicle_local_position", timestamp_sample=6_015_000, **where, **{**valid, "z_valid": False})
    assert tel.p == pytest.approx((1.0, -2.0, 3.0))  # invalid z: the odometry's position stays
    pair.publish("/fmu/out/vehicle_local_position", timestamp_sample=6_015_000, **where, **valid)
    assert tel.p == pytest.approx((4.0, -5.0, 6.0))
    pair.publish("/fmu/out/vehicle_land_detected", timestamp=6_016_000, landed=True)
    assert tel.landed and pair.link.bad == 0
