"""The SITL's PX4 uXRCE-DDS client (sitl.xrce) driven by a scripted agent (tests/xrce_scripted_agent.py), in
process with a scripted clock, and fuzzed with hypothesis (garbage, well-framed arbitrary submessages, mutated
DATA: counted, never raised, the client carries on); PX4's land detector (sitl.px4.land_detector) in the uORB
autopilot; and one e2e run of ``python -m sitl autopilot --link xrce``."""

from __future__ import annotations

import math
import socket
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.config import load_vehicle
from sitl.uorb.autopilot import UorbAutopilot
from sitl.uorb.telemetry import XRCE_RATES
from sitl.xrce.client import Phase, XrceClient
from sitl.xrce.entities import plan
from tests.harness import xrce_golden as golden
from tests.harness.paths import ROOT
from tests.harness.xrce_scripted_agent import ScriptedAgent
from tiltlink.wire import uorb
from tiltlink.wire.xrce import decode_message, decode_payload
from tiltlink.wire.xrce.data_payloads import Heartbeat
from tiltlink.wire.xrce.objects import CLIENT_OBJECT
from tiltlink.wire.xrce.session_payloads import GetInfo, Timestamp
from tiltlink.wire.xrce.streams import BestEffortInput

SIH = load_vehicle(ROOT / "configs" / "sih_quadx.toml")
NAN = math.nan


class Harness:
    """A client and a scripted agent joined by lists, with a scripted clock (wall [s], PX4 [ns])."""

    def __init__(self, version: str = "main", instance: int = 0, converged: int = 500, **kw: Any) -> None:
        self.samples: list[tuple[str, dict[str, Any]]] = []
        self.reports: list[str] = []
        self.client = XrceClient(plan(version, instance), lambda t, f: self.samples.append((t, f)),
                                 client_key=instance + 1, converged_samples=converged, report=self.reports.append,
                                 **kw)  # fmt: skip
        self.agent = ScriptedAgent()
        self.now = 0.0
        self.sent: list[bytes] = []
        self.drop_reliable: set[int] = set()
        """Indexes (0 = the participant) of the client's reliable messages lost on their first way."""
        self._reliable_seen = 0

    def px4_ns(self) -> int:
        return round(self.now * 1e9)

    def _to_agent(self, datagrams: list[bytes]) -> None:
        pending = list(datagrams)
        while pending:
            d = pending.pop(0)
            self.sent.append(d)
            if d[1] == 0x80 and d not in self.sent[:-1]:
                self._reliable_seen += 1
                if self._reliable_seen - 1 in self.drop_reliable:
                    continue
            for answer in self.agent.receive(d):
                pending.extend(self.client.receive(answer, self.now, self.px4_ns()))

    def run(self, seconds: float, step: float = 0.002) -> None:
        end = self.now + seconds
        while self.now < end:
            self.now += step
            self.agent.clock_ns += round(step * 1e9)
            self._to_agent(self.client.poll(self.now, self.px4_ns()))

    def until(self, phase: Phase, limit: float = 30.0) -> None:
        end = self.now + limit
        while self.client.phase is not phase and self.now < end:
            self.run(0.01)
        assert self.client.phase is phase, (self.client.phase, self.client.counters)

    def publish(self, topic: str, **fields: Any) -> None:
        self._to_agent(self.client.publish(topic, fields, self.now))

    def inject(self, datagram: bytes) -> list[bytes]:
        out = self.client.receive(datagram, self.now, self.px4_ns())
        self._to_agent(out)
        return out


def payloads(datagram: bytes) -> list[Any]:
    return [decode_payload(s) for s in decode_message(datagram).submessages]


# -- connecting ---------------------------------------------------------------------------------------------
def test_connect_sequence_matches_px4s_golden_datagrams() -> None:
    client = XrceClient(plan("main", 3), lambda t, f: None, client_key=4, report=lambda s: None)
    assert client.poll(0.0, 0) == [golden.PING_OUT_OF_SESSION]
    assert client.poll(1.9, 0) == []  # every 2 s until answered
    assert client.poll(2.0, 0) == [golden.PING_OUT_OF_SESSION]
    assert client.receive(golden.PONG_OUT_OF_SESSION, 2.1, 0) == [golden.CREATE_CLIENT]
    out = client.receive(golden.STATUS_AGENT, 2.2, 0)
    assert out == [golden.CREATE_PARTICIPANT[:-3] + b"\0\0\0"]  # PX4's padding is not zeroed
    [create] = payloads(out[0])
    assert create.representation.value == (
        "<dds><participant><rtps><name>px4_3/px4_micro_xrce_dds</name></rtps></participant></dds>"
    )
    assert client.receive(golden.STATUS_PARTICIPANT, 2.3, 0)[0] == golden.ACKNACK_FIRST
    assert client.phase is Phase.SYNC


def test_status_agent_stamped_0x80_is_ignored() -> None:
    h = Harness()
    h.agent.status_agent_session = 0x80
    h.run(3.0)
    assert h.client.phase is Phase.CONNECT
    assert h.client.counters["STATUS_AGENT not stamped with the session id 0x81 (ignored)"] >= 1
    h.agent.status_agent_session = 0x81
    h.until(Phase.RUNNING)


@pytest.mark.parametrize(
    ("version", "instance", "status", "local_position", "ack", "battery", "replier"),
    [
        ("v1.14", 0, "rt/fmu/out/vehicle_status", "rt/fmu/out/vehicle_local_position",
         "rt/fmu/out/vehicle_command_ack", "rt/fmu/out/battery_status", False),
        ("v1.15", 1, "rt/px4_1/fmu/out/vehicle_status", "rt/px4_1/fmu/out/vehicle_local_position",
         "rt/px4_1/fmu/out/vehicle_command_ack", "rt/px4_1/fmu/out/battery_status", True),
        ("v1.16", 0, "rt/fmu/out/vehicle_status_v1", "rt/fmu/out/vehicle_local_position",
         "rt/fmu/out/vehicle_command_ack", "rt/fmu/out/battery_status", True),
        ("main", 3, "rt/px4_3/fmu/out/vehicle_status_v2", "rt/px4_3/fmu/out/vehicle_local_position_v1",
         "rt/px4_3/fmu/out/vehicle_command_ack_v1", "rt/px4_3/fmu/out/battery_status_v1", True),
    ],
)  # fmt: skip
def test_entities_have_px4s_names_and_order_per_version(
    version: str, instance: int, status: str, local_position: str, ack: str, battery: str, replier: bool
) -> None:
    h = Harness(version, instance)
    h.until(Phase.RUNNING)
    names = h.agent.topic_names()
    ns = f"rt/px4_{instance}" if instance else "rt"
    assert names[:6] == [
        f"{ns}/fmu/in/{t}"
        for t in (
            "offboard_control_mode",
            "vehicle_rates_setpoint",
            "vehicle_command",
            "vehicle_thrust_setpoint",
            "vehicle_torque_setpoint",
            "actuator_motors",
        )
    ]
    out = f"{ns}/fmu/out"
    assert names[6:] == [battery, f"{out}/sensor_combined", f"{out}/vehicle_attitude", ack,
                         f"{out}/vehicle_control_mode", f"{out}/vehicle_global_position", f"{out}/vehicle_gps_position",
                         f"{out}/vehicle_land_detected", local_position, f"{out}/vehicle_odometry", status]  # fmt: skip
    kinds = [c.kind for c in h.agent.creates]
    assert kinds[0] == 1 and kinds[1:19] == [2, 4, 6] * 6 and kinds[19:52] == [2, 3, 5] * 11
    assert (kinds[52:] == [8]) is replier and ("service" in h.agent.reads) is replier
    # one reliable datagram per topic, each READ_DATA in front of the next CREATE
    reliable = [d for d in h.sent if d[1] == 0x80]
    first_reader = [type(p).__name__ for p in payloads(reliable[2])]
    assert first_reader == ["ReadData", "Create", "Create", "Create"]
    assert all(c.replace for c in h.agent.creates)
    assert sorted(h.agent.reads) == sorted([n for n in names if "/in/" in n] + (["service"] if replier else []))


def test_time_sync_83_per_second_until_500_good_samples_then_once_a_second() -> None:
    h = Harness()
    h.until(Phase.RUNNING)
    first_topic = next(i for i, d in enumerate(h.sent) if len(payloads(d)) >= 3)
    stamps = [d for d in h.sent[:first_topic] if any(isinstance(p, Timestamp) for p in payloads(d))]
    assert len(stamps) == 500  # then the entities
    assert h.now == pytest.approx(500 / 83.0, abs=0.2)  # scripted clock: 6.0 s of it, as PX4 took
    before = h.agent.timestamps
    h.run(5.0)
    assert h.agent.timestamps - before in (4, 5, 6)
    assert h.client.offset_us == pytest.approx((h.agent.clock_ns - h.px4_ns()) / 1000, abs=3000)
    h.publish("/fmu/out/vehicle_attitude", timestamp=1_000_000, timestamp_sample=1_000_000)
    name, body, _ = h.agent.writes[-1]
    assert name == "rt/fmu/out/vehicle_attitude"
    stamp = uorb.layout("VehicleAttitude", "main").decode_body(body)["timestamp"]
    assert stamp == 1_000_000 + h.client.offset_us  # in the agent's clock


# -- samples -----------------------------------------------------------------------------------------------
def test_data_is_routed_by_the_read_data_request_id_and_stale_ones_dropped() -> None:
    h = Harness(converged=5)
    h.until(Phase.RUNNING)
    ocm = uorb.layout("OffboardControlMode", "main")
    # PX4 main's golden offboard_control_mode body (direct_actuator), re-framed for this session's reader
    body = golden.DATA_OFFBOARD_MODE[12:27]
    h.inject(h.agent.data("rt/fmu/in/offboard_control_mode", ocm, ocm.decode_body(body), seq=5))
    assert h.samples[-1][0] == "/fmu/in/offboard_control_mode" and h.samples[-1][1]["direct_actuator"] is True
    motors = uorb.layout("ActuatorMotors", "main")
    h.inject(h.agent.data("rt/fmu/in/actuator_motors", motors, {"control": [0.5] * 4 + [NAN] * 8}, seq=6))
    assert h.samples[-1][0] == "/fmu/in/actuator_motors" and h.samples[-1][1]["control"][0] == 0.5
    n = len(h.samples)
    h.inject(h.agent.data("rt/fmu/in/actuator_motors", motors, {}, seq=6))  # not newer: dropped
    h.inject(b"\x81\x01\x07\x00" + golden.DATA_MOTORS[4:])  # PX4 main's request id, not this session's
    assert len(h.samples) == n
    assert h.client.counters["best-effort message not newer than the last (dropped)"] == 1
    assert h.client.counters["DATA for no READ_DATA of this session (dropped)"] == 1


def test_vehicle_command_service_is_answered_with_the_ack() -> None:
    h = Harness(converged=5)
    h.until(Phase.RUNNING)
    identity = b"PYAGENT-GUID\0\0\x01\x03" + bytes(4) + (1).to_bytes(4, "little")
    cmd = uorb.layout("VehicleCommand", "main")
    h.inject(h.agent.service_request(cmd, {"command": 400, "param1": 1.0, "target_system": 1}, identity))
    assert h.samples[-1][0] == "/fmu/in/vehicle_command" and h.samples[-1][1]["command"] == 400
    h.publish("/fmu/out/vehicle_command_ack", timestamp=7, command=400, result=0)
    [reply] = h.agent.replies
    assert reply[:24] == identity
    assert uorb.layout("VehicleCommandAck", "main").decode_body(reply, 24)["command"] == 400


def test_garbage_datagrams_are_counted_not_fatal() -> None:
    h = Harness(converged=5)
    h.until(Phase.RUNNING)
    for junk in (
        b"",
        b"\x81",
        b"\x81\x01\x00\x00\x09\x01\xff\x00",
        bytes(range(40)),
        b"\x81\x00\x00\x00\x63\x01\x00\x00",
    ):
        h.inject(junk)
    assert h.client.phase is Phase.RUNNING
    assert h.client.counters["garbage datagram"] >= 2
    assert sum(h.client.counters.values()) >= 5


def test_four_unanswered_pings_delete_the_session_and_it_starts_over() -> None:
    h = Harness(converged=5)
    h.until(Phase.RUNNING)
    h.run(3.0)
    assert h.agent.pings >= 2 and h.client.phase is Phase.RUNNING  # idle agent: pings about 1/s, answered
    h.agent.answer_pings = False
    silent_at, sent_before = h.now, len(h.sent)
    h.until(Phase.PING, limit=10.0)
    after = [(d, payloads(d)) for d in h.sent[sent_before:]]
    pings = [d for d, ps in after if any(isinstance(p, GetInfo) for p in ps) and d[0] == 0x81]
    deletes = [ps[0] for d, ps in after if ps and type(ps[0]).__name__ == "Delete"]
    assert len(pings) == 4 and len(deletes) == 1 and deletes[0].object_id == CLIENT_OBJECT
    assert 4.0 <= h.now - silent_at <= 6.5  # PX4: about 6 s
    h.agent.answer_pings = True
    h.until(Phase.RUNNING)
    assert h.client.sessions == 2


def test_lost_reliable_messages_are_resent_on_acknack_after_a_heartbeat() -> None:
    h = Harness(converged=5)
    h.drop_reliable = {3}  # the third reader's CREATE
    h.until(Phase.RUNNING)
    reliable = [d for d in h.sent if d[1] == 0x80]
    lost = reliable[3]
    assert reliable.count(lost) == 2  # sent, lost, sent again
    between = h.sent[h.sent.index(lost) + 1 : len(h.sent) - h.sent[::-1].index(lost) - 1]
    beats = [p for d in between for p in payloads(d) if isinstance(p, Heartbeat)]
    assert beats and beats[0].stream_id == 0x80 and beats[0].first_unacked == int.from_bytes(lost[2:4], "little")
    assert len(h.agent.topic_names()) == 17


def test_sequence_numbers_wrap_past_65535() -> None:
    h = Harness(converged=5, seq_start=65533)
    h.until(Phase.RUNNING)
    h.agent.writes.clear()
    for k in range(6):
        h.publish("/fmu/out/vehicle_attitude", timestamp=k + 1)
    assert [seq for _, _, seq in h.agent.writes] == [65533, 65534, 65535, 0, 1, 2]
    agent_side = BestEffortInput(adopt_first=True)
    assert all(agent_side.accept(s) for s in (65533, 65534, 65535, 0, 1, 2))


# -- PX4's land detector in direct_actuator ----------------------------------------------------------------
def _send(ap: UorbAutopilot, topic: str, **fields: Any) -> bool:
    """A sample as the XRCE client hands it over: every field of PX4 main's layout."""
    layout = next(r.layout for r in plan("main").readers if r.topic == topic)
    return ap.receive_fields(topic, {**layout.defaults(), **fields})


def _fly_motors(thrust_hint: bool, distance_sensor: bool) -> UorbAutopilot:
    ap = UorbAutopilot(SIH, lambda t, f: None, XRCE_RATES, distance_sensor=distance_sensor, report=lambda s: None)
    hover = ap.hover_thrust
    for k in range(round(12.0 / ap.control_period)):
        if k % 12 == 0:
            _send(ap, "/fmu/in/offboard_control_mode", direct_actuator=True)
        if k == 25:
            for cmd, p1, p2 in ((176, 1.0, 6.0), (400, 1.0, 0.0)):
                _send(ap, "/fmu/in/vehicle_command", command=cmd, param1=p1, param2=p2, target_system=1,
                      target_component=1)  # fmt: skip
            ap.process_commands()
        z = float(ap.vehicle.state.p[2])
        climb = min(max(1.5 * (2.0 - z), -1.0), 1.2)  # [m/s] up to 2 m, then hold there
        u = hover * (1.0 + 0.6 * (climb - float(ap.vehicle.state.v[2])))
        if thrust_hint:
            _send(ap, "/fmu/in/vehicle_thrust_setpoint", xyz=(0.0, 0.0, -u))
        _send(ap, "/fmu/in/actuator_motors", control=[u] * 4 + [NAN] * 8)
        ap.tick()
        if ap.commander.armed is False and k > 100:
            break
    return ap


def test_motors_without_the_thrust_hint_are_disarmed_in_the_air_as_on_px4() -> None:
    ap = _fly_motors(thrust_hint=False, distance_sensor=False)
    assert not ap.commander.armed and ap.commander.disarm_reason == "landing"
    assert float(ap.vehicle.state.p[2]) > 1.0  # in the air


@pytest.mark.parametrize(("hint", "sensor"), [(True, False), (False, True)])
def test_the_thrust_hint_or_a_distance_sensor_keeps_it_flying(hint: bool, sensor: bool) -> None:
    ap = _fly_motors(thrust_hint=hint, distance_sensor=sensor)
    assert ap.commander.armed and not ap.land.landed
    assert float(ap.vehicle.state.p[2]) > 1.0


# -- e2e ---------------------------------------------------------------------------------------------------
def _free_udp_port() -> tuple[socket.socket, int]:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s, s.getsockname()[1]


# -- fuzz: whatever the agent sends, the client counts it and carries on ------------------------------------
def _running() -> Harness:
    h = Harness(converged=5)
    h.until(Phase.RUNNING)
    return h


def _still_serves(h: Harness) -> None:
    """The client is (again, should the garbage have made a valid DELETE) in a session and publishes."""
    h.until(Phase.RUNNING)
    assert h.client.publish("/fmu/out/vehicle_attitude", {"timestamp": 1}, h.now)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.binary(max_size=120), max_size=8))
def test_arbitrary_datagrams_in_session_never_raise(datagrams: list[bytes]) -> None:
    h = _running()
    for d in datagrams:
        h.inject(d)
    _still_serves(h)


@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from([0x00, 0x01, 0x80]),
    st.integers(0, 0xFFFF),
    st.lists(st.tuples(st.integers(0, 20), st.integers(0, 255), st.binary(max_size=64)), min_size=1, max_size=4),
)
def test_well_framed_arbitrary_submessages_never_raise(
    stream: int, seq: int, subs: list[tuple[int, int, bytes]]
) -> None:
    """A valid session header with submessages of any id, flags and payload (the framing right, the rest not)."""
    h = _running()
    body = b"".join(
        bytes([sid, flags]) + len(payload).to_bytes(2, "little") + payload + bytes(-len(payload) % 4)
        for sid, flags, payload in subs
    )
    h.inject(bytes([0x81, stream]) + seq.to_bytes(2, "little") + body)
    _still_serves(h)


@settings(max_examples=150, deadline=None)
@given(st.data())
def test_truncated_and_mutated_data_for_a_reader_never_raise(data: st.DataObject) -> None:
    """DATA for PX4's actuator_motors reader with its body cut short or bytes changed: dropped and counted."""
    h = _running()
    motors = uorb.layout("ActuatorMotors", "main")
    good = bytearray(h.agent.data("rt/fmu/in/actuator_motors", motors, {"control": [0.5] * 4 + [NAN] * 8}, seq=7))
    cut = data.draw(st.integers(0, len(good)))
    for i in data.draw(st.lists(st.integers(0, len(good) - 1), max_size=6)):
        good[i] = data.draw(st.integers(0, 255))
    n = len(h.samples)
    h.inject(bytes(good[:cut]))
    _still_serves(h)
    if cut < 16:  # not even the DATA header and its ids: nothing can have been delivered
        assert len(h.samples) == n


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=80))
def test_garbage_before_a_session_never_raises_and_it_still_connects(junk: bytes) -> None:
    h = Harness(converged=5)
    h.inject(junk)
    h.until(Phase.RUNNING)


@pytest.mark.parametrize("module", ["sitl.uorb.autopilot", "sitl.xrce.role", "sitl.zenoh.autopilot"])
def test_the_roles_modules_import_first_in_a_fresh_interpreter(module: str) -> None:
    """Each imported first, as this file does. sitl.autopilot's package must not import its server: the server
    imports these roles, which import sitl.autopilot.commands, a cycle that a whole-suite run hides (another file
    imports sitl.autopilot first), so it is checked in a fresh interpreter."""
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", f"import {module}"], cwd=ROOT, capture_output=True, text=True,
                       env={"PYTHONPATH": str(ROOT), "PATH": ""}, timeout=60)  # fmt: skip
    assert r.returncode == 0, r.stderr[-600:]
