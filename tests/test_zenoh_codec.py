"""The Zenoh link's pure parts: CDR layouts (sizes and offsets as PX4 sends them), decoding from the front,
token parsing, locators, and PX4's allocator normalization."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tiltlink.control.config import load_config
from tiltlink.link.errors import LinkError
from tiltlink.link.zenoh import messages as m
from tiltlink.link.zenoh.cdr import CdrError, MessageType
from tiltlink.link.zenoh.discovery import parse_token
from tiltlink.link.zenoh.session import parse_locator
from tiltlink.px4.setpoints import torque_thrust_setpoint
from tiltlink.px4.units import allocator_units

ROOT = Path(__file__).resolve().parents[1]
HASH = "78573ab1d26b08f3f494a16476cc896af5f8dceb64f6f723b4a2533ff2fbd321"

#: body sizes as PX4 main serializes them (px4-zenoh.md); VehicleLandDetected: the leading fields we read
SIZES = {
    m.OFFBOARD_CONTROL_MODE: 15,
    m.ACTUATOR_MOTORS: 68,
    m.VEHICLE_THRUST_SETPOINT: 28,
    m.VEHICLE_TORQUE_SETPOINT: 28,
    m.VEHICLE_RATES_SETPOINT: 33,
    m.VEHICLE_COMMAND: 56,
    m.VEHICLE_COMMAND_ACK: 25,
    m.VEHICLE_ODOMETRY: 114,
    m.VEHICLE_ATTITUDE: 49,
    m.VEHICLE_ANGULAR_VELOCITY: 40,
    m.VEHICLE_STATUS: 81,
}


@pytest.mark.parametrize("msg", list(SIZES), ids=lambda t: t.name)
def test_body_sizes_are_pxs(msg: MessageType) -> None:
    assert msg.size == SIZES[msg]


def _offset(msg: MessageType, field: str) -> int:
    """Byte offset of ``field`` in the body, found by encoding a marker value (independent of the layout code)."""
    zero = msg.codec.encode({})
    kind = next(k for n, k, _ in msg.fields if n == field)
    marker = {"u8": 0xA5, "bool": True, "u16": 0xA5A5, "u32": 0xA5A5A5A5, "f32": -1.2345, "f64": -1.2345,
              "u64": 0xA5A5A5A5A5A5A5A5, "i32": -0x5A5A5A5A, "i8": -91}[kind]  # fmt: skip
    count = next(c for n, _, c in msg.fields if n == field)
    body = msg.codec.encode({field: marker if count == 1 else [marker] * count})
    diff = [i for i, (a, b) in enumerate(zip(zero, body)) if a != b]
    return diff[0] - 4


@pytest.mark.parametrize(
    ("msg", "field", "offset"),
    [
        (m.ACTUATOR_MOTORS, "control", 20),
        (m.VEHICLE_COMMAND, "param5", 24),
        (m.VEHICLE_COMMAND, "command", 44),
        (m.VEHICLE_COMMAND, "source_component", 52),
        (m.VEHICLE_COMMAND, "from_external", 55),
        (m.VEHICLE_COMMAND_ACK, "result_param2", 16),
        (m.VEHICLE_COMMAND_ACK, "target_component", 22),
        (m.VEHICLE_ODOMETRY, "position", 20),
        (m.VEHICLE_ODOMETRY, "q", 32),
        (m.VEHICLE_ODOMETRY, "velocity", 52),
        (m.VEHICLE_ODOMETRY, "angular_velocity", 64),
        (m.VEHICLE_ODOMETRY, "quality", 113),
        (m.VEHICLE_STATUS, "nav_state_timestamp", 32),
        (m.VEHICLE_STATUS, "nav_state", 41),
        (m.VEHICLE_STATUS, "valid_nav_states_mask", 44),
        (m.VEHICLE_STATUS, "failsafe", 56),
        (m.VEHICLE_STATUS, "system_id", 67),
        (m.VEHICLE_STATUS, "pre_flight_checks_pass", 80),
    ],
)
def test_field_offsets_are_pxs(msg: MessageType, field: str, offset: int) -> None:
    assert _offset(msg, field) == offset


def test_decoding_reads_the_body_from_the_front_and_ignores_trailing_bytes() -> None:
    body = m.VEHICLE_ODOMETRY.codec.encode({"timestamp": 7, "q": [1.0, 0.0, 0.0, 0.0], "quality": -3})
    assert len(body) == 4 + 114
    d = m.VEHICLE_ODOMETRY.codec.decode(body + bytes(range(26)))  # PX4: 140 B on the wire
    assert d["timestamp"] == 7 and d["q"] == [1.0, 0.0, 0.0, 0.0] and d["quality"] == -3


def test_short_payloads_and_wrong_encapsulation_are_errors() -> None:
    body = m.VEHICLE_STATUS.codec.encode({"system_id": 1})
    with pytest.raises(CdrError, match="need 85"):
        m.VEHICLE_STATUS.codec.decode(body[:-1])
    with pytest.raises(CdrError, match="little endian"):
        m.VEHICLE_STATUS.codec.decode(b"\x00\x00" + body[2:])  # big-endian CDR


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_garbage_never_crashes_a_decoder(data: bytes) -> None:
    for msg in SIZES:
        try:
            msg.codec.decode(data)
        except CdrError:
            pass


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(width=32, allow_nan=False), min_size=12, max_size=12),
    st.integers(0, 2**64 - 1),
)
def test_actuator_motors_round_trip_matches_a_hand_written_layout(control: list[float], ts: int) -> None:
    payload = m.ACTUATOR_MOTORS.codec.pack(ts, ts, 3, *control)
    hand = b"\x00\x01\x00\x00" + struct.pack("<QQH2x12f", ts, ts, 3, *control)
    assert payload == hand
    assert m.ACTUATOR_MOTORS.codec.decode(payload)["control"] == list(struct.unpack("<12f", hand[24:]))


def test_liveliness_tokens_give_the_exact_key() -> None:
    tok = (
        "@ros2_lv/0/aabbccdd/0/11/MS/%/%/px4_aabbcc00000000000000000000000000/%fmu%in%actuator_motors/"
        f"px4_msgs::msg::dds_::ActuatorMotors_/RIHS01_{HASH}/::,7:,:,:,,"
    )
    ep = parse_token(tok)
    assert ep is not None and ep.kind == "MS" and ep.topic == "/fmu/in/actuator_motors" and ep.zid == "aabbccdd"
    assert ep.key == f"0/fmu/in/actuator_motors/px4_msgs::msg::dds_::ActuatorMotors_/RIHS01_{HASH}"
    node = "@ros2_lv/0/aabbccdd/0/0/NN/%/%/px4_aabbcc00000000000000000000000000"
    assert parse_token(node) is None and parse_token("@ros2_lv/x/y") is None and parse_token("0/fmu/out/x") is None


def test_locators() -> None:
    assert parse_locator("zenoh:tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"
    assert parse_locator("zenoh:") == "tcp/127.0.0.1:7447"
    for bad in ("zenoh:127.0.0.1:7447", "zenoh:tcp/127.0.0.1", "zenoh:tcp/127.0.0.1:99999", "udpin:1:2"):
        with pytest.raises(LinkError):
            parse_locator(bad)


def test_allocator_units_for_pxs_sih_quad_x_are_the_ones_observed_on_px4() -> None:
    u = allocator_units(load_config(ROOT / "configs" / "sih_quadx.toml").geometry)
    assert u.roll == pytest.approx(2 * math.sqrt(2) * 0.2 * 5.0)  # 2.828 N m
    assert u.pitch == pytest.approx(2.828427, rel=1e-6)
    assert u.yaw == pytest.approx(0.400)
    assert u.thrust == pytest.approx(20.0)


def test_allocator_units_for_a_plus_layout_count_only_the_rotors_that_act_on_the_axis() -> None:
    g = load_config(ROOT / "configs" / "hummingbird.toml").geometry  # plus, l = 0.17 m, 3.4 N
    u = allocator_units(g)
    # roll acts through 2 of 4 rotors: M_roll = (0, ±1/(2 l T)), norm sqrt(2)/(2 l T) / sqrt(2/2)
    assert u.roll == pytest.approx(math.sqrt(2) * g.arm_length * g.u_max)
    assert u.yaw == pytest.approx(4 * g.kappa * g.u_max) and u.thrust == pytest.approx(4 * g.u_max)


def test_torque_thrust_setpoint_is_frd_normalized_and_clamped() -> None:
    u = allocator_units(load_config(ROOT / "configs" / "sih_quadx.toml").geometry)
    roll, pitch, yaw, thr = torque_thrust_setpoint(10.0, (0.2828427, 0.2828427, 0.04), u)  # FLU torque
    assert (roll, pitch, yaw, thr) == pytest.approx((0.1, -0.1, -0.1, 0.5), rel=1e-6)
    assert torque_thrust_setpoint(100.0, (100.0, -100.0, math.nan), u) == (1.0, 1.0, -1.0, 1.0)


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(sorted(m.OUT_TOPICS)),
            st.one_of(
                st.binary(max_size=160),
                st.builds(lambda b: b"\x00\x01\x00\x00" + b, st.binary(min_size=0, max_size=160)),
            ),
            st.one_of(st.just(b""), st.binary(min_size=33, max_size=33)),
        ),
        max_size=20,
    )
)
def test_the_zenoh_link_survives_any_payload_on_any_topic(samples: list[tuple[str, bytes, bytes]]) -> None:
    """Hostile input at the bridge's Zenoh subscribers: garbage, short bodies, NaN/inf fields (random floats),
    foreign GIDs. No exception; what does not decode is counted; the state stays finite or is flagged."""
    from tiltlink.link.zenoh.vehicle import ZenohLink

    link = ZenohLink("motors", load_config(ROOT / "configs" / "sih_quadx.toml").geometry, "zenoh:tcp/127.0.0.1:1")
    link.gid = bytes(16)  # locked onto a vehicle; most random attachments are another one's
    for topic, payload, att in samples:
        link.feed(topic, payload, att)
    accepted = link.poll(0.0)
    assert accepted + link.bad + link.ignored <= len(samples)
    tel = link.telemetry
    if tel.n_att and tel.n_pos and tel.problem(max(tel.arr_att, tel.arr_pos)) is None:  # usable: finite, plausible
        assert all(math.isfinite(x) for x in (*tel.q, *tel.w, *tel.p, *tel.v))
