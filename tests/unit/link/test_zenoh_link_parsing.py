"""The Zenoh link's pure parts: token parsing, locators, PX4's allocator normalization, and hostile payloads at
its subscribers. The CDR codec and PX4's layouts are tested in tests/unit/wire/test_cdr.py and
tests/unit/wire/test_uorb_layouts.py."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.harness.paths import ROOT
from tiltlink.control.config import load_config
from tiltlink.link.errors import LinkError
from tiltlink.link.zenoh.session import parse_locator
from tiltlink.px4.setpoints import torque_thrust_setpoint
from tiltlink.px4.units import allocator_units
from tiltlink.wire.zenoh_names import ZENOH_OUTPUTS, parse_token

HASH = "78573ab1d26b08f3f494a16476cc896af5f8dceb64f6f723b4a2533ff2fbd321"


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
            st.sampled_from(sorted(t.name for t in ZENOH_OUTPUTS)),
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
