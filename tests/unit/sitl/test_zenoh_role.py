"""The SITL's Zenoh role without a network: PX4's trailing bytes and locators, PX4's allocator units, and the
autopilot driven sample by sample in process (OFFBOARD rules, the three set-point paths, commands, hostile input
fuzzed with hypothesis). The wire formats are tested in tests/unit/wire/. The same role over a real router
is in tests/e2e/test_sitl_zenoh_raw_client.py."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sitl.config import load_vehicle
from sitl.px4.mixer import Px4Mixer
from sitl.zenoh.autopilot import ZenohAutopilot
from sitl.zenoh.session import locator_port, trailing_bytes
from tests.harness.paths import ROOT
from tiltlink.wire.vehicle_config import rotor_layout
from tiltlink.wire.zenoh_names import ZENOH_INPUTS as INPUTS
from tiltlink.wire.zenoh_names import ZENOH_TOPICS as TOPICS

SIH = load_vehicle(ROOT / "configs" / "sih_quadx.toml")
HOVER = 1.0 * 9.81 / (4 * 5.0)  # SIH: m g / (n T_max), linear thrust curve
NAN = math.nan


def test_trailing_bytes_like_px4() -> None:
    import random

    rng = random.Random(0)
    for size in (15, 25, 49, 81, 114):
        n = len(trailing_bytes(size, rng))
        assert 24 <= n <= 31 and (4 + size + n) % 8 == 0


def test_locator_ports() -> None:
    assert locator_port("tcp/127.0.0.1:7447") == 7447 and locator_port("tcp/[::1]:17447#iface=lo") == 17447


# -- PX4's control-allocator units ------------------------------------------------------------------------------
def test_allocator_units_for_sih_quad_x_and_plus() -> None:
    m = Px4Mixer(SIH.positions, SIH.spin, SIH.kappa, SIH.u_max, normalization="allocator")
    assert m.torque_authority() == pytest.approx([2.828427, 2.828427, 0.4], abs=1e-5)
    assert m.u_max / m.scales[3] == pytest.approx(20.0)
    pos, spin = rotor_layout("plus", 0.2)
    plus = Px4Mixer(pos, spin, 0.02, 5.0, normalization="allocator")
    assert plus.torque_authority() == pytest.approx([math.sqrt(2.0), math.sqrt(2.0), 0.4], abs=1e-6)
    assert Px4Mixer(pos, spin, 0.02, 5.0).torque_authority()[0] == pytest.approx(2.0)  # v1.13 mixer: differs


# -- the autopilot in process ----------------------------------------------------------------------------------
class InProcess:
    """A ZenohAutopilot fed encoded samples; what it publishes is kept as (topic name, fields)."""

    def __init__(self, sysid: int = 1) -> None:
        self.out: list[tuple[str, dict[str, Any]]] = []
        self.reports: list[str] = []
        self.ap = ZenohAutopilot(SIH, lambda t, f: self.out.append((t.name, f)), sysid=sysid,
                                 report=self.reports.append)  # fmt: skip
        self.ap.zenoh_telemetry.per_step = True
        self.last_ocm_t = -1.0

    def send(self, name: str, **fields: Any) -> bool:
        topic = TOPICS[name]
        return self.ap.receive(topic.key(0), topic.layout.encode(fields))

    def command(self, cmd: int, *params: float, target: int = 1) -> int | None:
        n = len(self.acks())
        values = {f"param{i + 1}": p for i, p in enumerate(params)}
        self.send("/fmu/in/vehicle_command", command=cmd, target_system=target, target_component=1,
                  source_system=255, source_component=190, from_external=True, **values)  # fmt: skip
        self.ap.process_commands()
        acks = self.acks()
        assert len(acks) <= n + 1
        if len(acks) == n:
            return None
        assert acks[-1]["command"] == cmd and acks[-1]["target_system"] == 255
        assert acks[-1]["target_component"] == 190
        return int(acks[-1]["result"])

    def acks(self) -> list[dict[str, Any]]:
        return [f for n, f in self.out if n == "/fmu/out/vehicle_command_ack"]

    def status(self) -> dict[str, Any]:
        return [f for n, f in self.out if n == "/fmu/out/vehicle_status"][-1]

    def fly(self, seconds: float, mode: str, *values: Any, ocm: bool = True) -> None:
        """One set point per control period (ticks the clock), offboard_control_mode every 12th (about 20 Hz)."""
        flag = {"motors": "direct_actuator", "torque": "thrust_and_torque", "rates": "body_rate"}[mode]
        for k in range(round(seconds / self.ap.control_period)):
            if ocm and k % 12 == 0:
                self.send("/fmu/in/offboard_control_mode", **{flag: True})
                self.last_ocm_t = self.ap.t
            if mode == "motors":
                tick = self.send("/fmu/in/actuator_motors", control=[*values[0], *[NAN] * 8])
            elif mode == "torque":
                self.send("/fmu/in/vehicle_thrust_setpoint", xyz=(0.0, 0.0, -values[0]))
                tick = self.send("/fmu/in/vehicle_torque_setpoint", xyz=values[1])
            else:
                tick = self.send("/fmu/in/vehicle_rates_setpoint", roll=values[1][0], pitch=values[1][1],
                                 yaw=values[1][2], thrust_body=(0.0, 0.0, -values[0]))  # fmt: skip
            assert tick
            self.ap.tick()

    @property
    def z(self) -> float:
        return float(self.ap.vehicle.state.p[2])  # up


def test_offboard_needs_a_stream_to_arm_then_hovers_on_actuator_motors() -> None:
    sim = InProcess()
    assert sim.command(176, 1, 6) == 0  # OFFBOARD while disarmed without a stream: accepted (PX4)
    assert sim.status()["nav_state"] == 14
    assert sim.command(400, 1) == 1  # arming refused: TEMPORARILY_REJECTED
    sim.fly(0.5, "motors", [0.0] * 4)
    assert sim.status()["pre_flight_checks_pass"] is True
    assert sim.command(400, 1) == 0
    st_ = sim.status()
    assert (st_["arming_state"], st_["nav_state"], st_["failsafe"], st_["latest_arming_reason"]) == (2, 14, False, 4)
    sim.fly(0.7, "motors", [0.6] * 4)
    assert sim.z > 0.2
    sim.fly(3.0, "motors", [HOVER] * 4)  # linear drag (1 N per m/s, 1 kg) brakes the climb in about 1 s
    z0 = sim.z
    sim.fly(2.0, "motors", [HOVER] * 4)
    assert abs(sim.z - z0) < 0.1 and z0 > 0.4
    odo = [f for n, f in sim.out if n == "/fmu/out/vehicle_odometry"]
    assert odo[-1]["position"][2] == pytest.approx(-sim.z, abs=1e-5)  # NED
    assert odo[-1]["pose_frame"] == 1 and odo[-1]["velocity_frame"] == 1


def test_motor_i_is_rotor_i_in_px4s_order() -> None:
    """SIH quad-x order: 0 front-right (CCW), 1 rear-left (CCW), 2 front-left (CW), 3 rear-right (CW). More
    thrust on the left pair rolls right, on the front pair pitches up, on the CCW pair yaws clockwise (FRD +)."""
    for motors, axis in (([0.45, 0.55, 0.55, 0.45], 0), ([0.55, 0.45, 0.55, 0.45], 1), ([0.6, 0.6, 0.4, 0.4], 2)):
        sim = InProcess()
        sim.fly(0.3, "motors", [0.0] * 4)
        assert sim.command(176, 1, 6) == 0 and sim.command(400, 1) == 0
        sim.fly(0.6, "motors", [0.7] * 4)
        sim.fly(0.15, "motors", motors)
        w_frd = sim.ap.vehicle.state.w * np.array([1.0, -1.0, -1.0])
        assert w_frd[axis] > 0.05, (motors, w_frd)
        assert max(abs(w_frd[j]) for j in range(3) if j != axis) < 0.01 * abs(w_frd[axis]), (motors, w_frd)


def test_thrust_torque_and_rates_lift_off_and_turn_the_right_way() -> None:
    sim = InProcess()
    sim.fly(0.3, "torque", 0.0, (0.0, 0.0, 0.0))
    assert sim.command(176, 1, 6) == 0 and sim.command(400, 1) == 0
    sim.fly(1.0, "torque", 0.6, (0.0, 0.0, 0.0))
    assert sim.z > 0.4
    sim.fly(0.2, "torque", HOVER, (0.0, 0.0, 0.05))  # FRD +yaw: clockwise from above
    assert sim.ap.vehicle.state.w[2] < -0.05  # FLU z negative
    sim = InProcess()
    sim.fly(0.3, "rates", 0.0, (0.0, 0.0, 0.0))
    assert sim.command(176, 1, 6) == 0 and sim.command(400, 1) == 0
    sim.fly(1.0, "rates", 0.6, (0.0, 0.0, 0.0))
    assert sim.z > 0.4
    sim.fly(1.0, "rates", HOVER, (0.0, 0.0, 0.5))
    assert -sim.ap.vehicle.state.w[2] == pytest.approx(0.5, abs=0.1)


def test_offboard_loss_fails_safe_to_rtl_2_s_after_the_last_proof_of_life() -> None:
    sim = InProcess()
    sim.fly(0.3, "motors", [0.0] * 4)
    assert sim.command(176, 1, 6) == 0 and sim.command(400, 1) == 0
    sim.fly(1.0, "motors", [0.6] * 4)
    t_last = sim.last_ocm_t
    sim.fly(1.9, "motors", [HOVER] * 4, ocm=False)  # set points still come, offboard_control_mode stopped
    assert sim.status()["nav_state"] == 14 and not sim.status()["failsafe"]  # past COM_OF_LOSS_T: no trace yet
    sim.fly(0.2, "motors", [HOVER] * 4, ocm=False)
    st_ = sim.status()
    assert (st_["nav_state"], st_["failsafe"], st_["arming_state"], st_["nav_state_user_intention"]) == (5, True, 2, 14)
    # the switch comes 2 s after the last proof of life (COM_OF_LOSS_T 1 s + 1 s, as observed on PX4)
    assert (st_["nav_state_timestamp"] / 1e6 - t_last) == pytest.approx(2.0, abs=0.01)
    assert any("Failsafe" in r for r in sim.reports)


def test_commands_addressed_elsewhere_are_dropped_and_unknown_ones_unsupported() -> None:
    sim = InProcess(sysid=3)
    assert sim.command(400, 1, target=1) is None
    assert sim.command(400, 1, target=77) is None
    assert sim.command(31999, target=3) == 3
    assert sim.command(176, 1, 4, 3, target=0) == 0  # broadcast, AUTO.LOITER
    assert sim.command(176, 1, 9, 0, target=3) == 1  # a mode the SITL does not fly
    assert sim.command(400, NAN, target=3) == 2
    assert sim.status()["system_id"] == 3
    assert sim.ap.counters["vehicle_command for another system or component (dropped, no ack)"] == 2


def test_bad_input_is_counted_and_reported_once() -> None:
    sim = InProcess()
    motors = TOPICS["/fmu/in/actuator_motors"]
    for _ in range(3):
        assert not sim.ap.receive(motors.key(0), b"\x00\x01\x00\x00" + bytes(10))
        assert not sim.ap.receive("0/fmu/in/actuator_motors/px4_msgs::msg::dds_::ActuatorMotors_/RIHS01_00", b"")
    assert sim.send("/fmu/in/actuator_motors", control=[math.inf] * 4 + [0.0] * 8)  # all the same: a tick
    assert not sim.send("/fmu/in/vehicle_thrust_setpoint", xyz=(0.0, NAN, 0.0))
    assert not sim.send("/fmu/in/offboard_control_mode", position=True)
    c = sim.ap.counters
    assert c["payload that could not be decoded on /fmu/in/actuator_motors"] == 3
    assert c["sample on a key this autopilot does not subscribe to"] == 3
    assert c["non-finite setpoint rejected"] == 2
    assert sum("could not be decoded" in r for r in sim.reports) == 1
    assert not sim.ap.commander.offboard_alive(sim.ap.t)  # none of it was proof of life


def test_another_domain_is_the_first_key_segment() -> None:
    ap = ZenohAutopilot(SIH, lambda t, f: None, domain=5)
    topic = TOPICS["/fmu/in/offboard_control_mode"]
    payload = topic.layout.encode({"direct_actuator": True})
    assert not ap.receive(topic.key(0), payload)
    assert ap.counters["sample on a key this autopilot does not subscribe to"] == 1
    ap.receive(topic.key(5), payload)
    assert ap.commander.offboard_alive(ap.t) and ap.sp_kind == "motors"
    assert topic.key(5).startswith("5/fmu/in/offboard_control_mode/")


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(which=st.sampled_from([t.name for t in INPUTS]), payload=st.binary(max_size=120),
       header=st.booleans())  # fmt: skip
def test_fuzzed_payloads_never_crash_and_are_counted(which: str, payload: bytes, header: bool) -> None:
    sim = _FUZZ_SIM
    data = (b"\x00\x01\x00\x00" + payload) if header else payload
    before = sum(sim.ap.counters.values())
    sim.ap.receive(TOPICS[which].key(0), data)
    sim.ap.process_commands()
    sim.ap.tick()
    if len(data) < 4 + TOPICS[which].layout.size or data[:2] != b"\x00\x01":
        assert sum(sim.ap.counters.values()) == before + 1
    assert all(math.isfinite(x) for x in sim.ap.rotor_thrust)
    assert all(math.isfinite(x) for x in sim.ap.vehicle.state.p)


_FUZZ_SIM = InProcess()
