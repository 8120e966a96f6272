"""tiltlink.link.mavlink.outputs: each normalization is the exact inverse of what the receiving side (the built-in SITL,
PX4's v1.13 mixer) applies, and every command is finite and in range whatever the input."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.config import load_vehicle
from sitl.dynamics import thrust_from_command
from sitl.hil import decode_controls
from sitl.px4.mixer import Px4Mixer
from tests.harness.paths import ROOT
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, VehicleState, output_is_finite
from tiltlink.control.quat import from_axis_angle
from tiltlink.control.reference import Reference
from tiltlink.link import encoder as normalizations
from tiltlink.link.mavlink import outputs
from tiltlink.px4 import setpoints

CONFIGS = [ROOT / "configs" / "hummingbird.toml", ROOT / "configs" / "sih_quadx.toml"]
anything = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_motor_command_inverts_the_sitl_thrust_curve(rel: float, fac: float) -> None:
    params = dataclasses.replace(load_vehicle(CONFIGS[0]), thrust_model_factor=fac)
    u = params.u_min + rel * (params.u_max - params.u_min)
    c = setpoints.motor_command(u, params.u_max, fac)
    assert 0.0 <= c <= 1.0
    assert thrust_from_command(c, params) == pytest.approx(u, rel=1e-9, abs=1e-12)
    assert setpoints.motor_thrust(c, params.u_min, params.u_max, fac) == pytest.approx(u, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_motors_message_round_trip_through_sitl_decoder(path: Path) -> None:
    cfg = load_config(path)
    params = load_vehicle(path)
    enc = outputs.OutputEncoder("motors", cfg.geometry)
    out = _control_output(cfg, tilt_deg=5.0)
    cmds = enc.commands(out)
    msg = enc.message(cmds, 123, armed=True)
    got = decode_controls(list(msg.controls), msg.mode, params)
    assert got.armed and got.non_finite == 0 and got.out_of_range == 0
    assert np.allclose(got.thrusts, out.u, rtol=1e-6)  # float32 on the wire
    off = decode_controls(list(enc.message(cmds, 0, armed=False).controls), HIL_MODE := 1, params)
    assert not off.armed and off.thrusts == (0.0,) * cfg.geometry.n_rotors and HIL_MODE == 1


def _control_output(cfg, tilt_deg: float, yaw_err_deg: float = 30.0):  # type: ignore[no-untyped-def]
    """A ControlOutput with a moderate attitude error: all rotor thrusts strictly inside their limits."""
    ctrl = Controller(cfg)
    q = from_axis_angle((1.0, 0.3, 0.0), math.radians(tilt_deg))
    state = VehicleState(0.0, (0.0, 0.0, 1.0), (0.1, 0.0, 0.0), q, (0.2, -0.1, 0.05))
    ref = Reference((0.2, 0.0, 1.0), yaw=math.radians(yaw_err_deg) * 0.1)
    out = ctrl.step(state, ref)
    g = cfg.geometry
    assert all(g.u_min < u < g.u_max for u in out.u), "test needs an unsaturated allocation"
    return out


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_torque_thrust_reproduces_rotor_thrusts_through_px4_mixer(path: Path) -> None:
    """Group-0 controls mixed by PX4's v1.13 tables (airmode 2) give back exactly the allocated thrusts."""
    cfg = load_config(path)
    g = cfg.geometry
    out = _control_output(cfg, tilt_deg=10.0)
    enc = outputs.OutputEncoder("torque-thrust", g)
    cmds = enc.commands(out)
    mixer = Px4Mixer(g.positions, g.spin, g.kappa, g.u_max)
    rel = mixer.mix(np.array(cmds), airmode=2)
    assert np.allclose(rel * g.u_max, out.u, rtol=1e-9, atol=1e-9)
    # and the SITL's physical <-> normalized formulas agree with ours
    f, tau = normalizations.torque_thrust_from_controls(cmds, enc.tt_scales, g.u_max)
    assert f == pytest.approx(out.f) and np.allclose(tau, out.tau)
    w = mixer.wrench_from_controls(np.array(cmds))  # FRD (tau_x, tau_y, tau_z, f)
    assert np.allclose(w, (out.tau[0], -out.tau[1], -out.tau[2], out.f))
    msg = enc.message(cmds, 5_000_000)
    assert msg.group_mlx == 0 and list(msg.controls[:4]) == pytest.approx(cmds, rel=1e-6)


def test_rates_mode_sends_frd_rates_and_normalized_thrust() -> None:
    cfg = load_config(CONFIGS[0])
    g = cfg.geometry
    enc = outputs.OutputEncoder("rates", g, target_system=7, target_component=3, max_rate=10.0)
    out = _control_output(cfg, tilt_deg=10.0)
    p, q, r, thrust = enc.commands(out)
    assert (p, q, r) == pytest.approx((out.rates_sp[0], -out.rates_sp[1], -out.rates_sp[2]))
    assert thrust == pytest.approx(out.f_des / (g.n_rotors * g.u_max))
    msg = enc.message((p, q, r, thrust), 2_500_000)
    assert msg.type_mask == 128 and (msg.target_system, msg.target_component) == (7, 3)
    assert msg.time_boot_ms == 2500
    assert (msg.body_roll_rate, msg.thrust) == pytest.approx((p, thrust), rel=1e-6)
    # clamped to +-max_rate and [0, 1]
    big = out._replace(rates_sp=(100.0, -100.0, 0.0), f_des=1e3)
    assert enc.commands(big) == (10.0, 10.0, -0.0, 1.0)


@settings(max_examples=300, deadline=None)
@given(st.lists(anything, min_size=4, max_size=4), st.tuples(anything, anything, anything), anything, anything)
def test_commands_always_finite_and_in_range(u, rates, f, fdes) -> None:  # type: ignore[no-untyped-def]
    cfg = load_config(CONFIGS[0])
    base = _control_output(cfg, tilt_deg=5.0)
    out = base._replace(u=tuple(u), rates_sp=rates, tau=rates, f=f, f_des=fdes)
    for mode in outputs.MODES:
        enc = outputs.OutputEncoder(mode, cfg.geometry)
        cmds = enc.commands(out)
        assert all(math.isfinite(c) for c in cmds)
        if mode == "motors":
            assert all(0.0 <= c <= 1.0 for c in cmds)
        elif mode == "torque-thrust":
            assert all(-1.0 <= c <= 1.0 for c in cmds[:3]) and 0.0 <= cmds[3] <= 1.0
        else:
            assert all(abs(c) <= enc.max_rate for c in cmds[:3]) and 0.0 <= cmds[3] <= 1.0
    assert output_is_finite(out) == all(math.isfinite(x) for x in (*u, *rates, f, fdes))


def test_unknown_mode_is_refused() -> None:
    cfg = load_config(CONFIGS[0])
    with pytest.raises(ValueError, match="unknown output mode"):
        outputs.OutputEncoder("servo", cfg.geometry)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.floats(-50, 50, width=32), min_size=4, max_size=4),
    st.integers(0, 2**40),
    st.booleans(),
    st.integers(0, 255),
)
def test_fast_frames_equal_pymavlink_pack(cmds, t_us, armed, seq) -> None:  # type: ignore[no-untyped-def]
    from tiltlink.wire.mavlink import new_parser

    cfg = load_config(CONFIGS[0])
    for mode in outputs.MODES:
        enc = outputs.OutputEncoder(mode, cfg.geometry, target_system=1, target_component=1)
        mav = new_parser(255, 190)
        mav.seq = seq
        want = enc.message(tuple(cmds), t_us, armed).pack(mav)
        got = enc.packer.pack(enc.wire(tuple(cmds), t_us, armed), seq, 255, 190)
        assert got == want, mode


@settings(max_examples=100, deadline=None)
@given(
    st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda a: sum(x * x for x in a) > 1e-3),
    st.floats(0.0, 2.5),
    st.floats(-3.0, 3.0),
)
def test_rates_mode_reproduces_law_21_through_a_kd_rate_loop(axis, angle, yaw) -> None:  # type: ignore[no-untyped-def]
    """At rest (omega = 0, no feed-forward), a rate loop tau = K_d (omega_sp - omega) on the vehicle, fed the
    FRD rates we send, applies exactly the law's desired torque (FLU)."""
    cfg = load_config(CONFIGS[0])
    a = cfg.attitude
    ctrl = Controller(cfg)
    state = VehicleState(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), from_axis_angle(axis, angle), (0.0, 0.0, 0.0))
    out = ctrl.step(state, Reference((0.3, -0.2, 1.2), yaw=yaw))
    enc = outputs.OutputEncoder("rates", cfg.geometry, max_rate=1e6)
    p, q, r, _ = enc.commands(out)
    tau_frd = (a.kd_xy * p, a.kd_xy * q, a.kd_z * r)  # what the autopilot's K_d rate loop applies (omega = 0)
    tau_flu = (tau_frd[0], -tau_frd[1], -tau_frd[2])
    assert np.allclose(tau_flu, out.tau_des, rtol=1e-9, atol=1e-9)


def test_torque_thrust_scales_for_plus_x_and_a_custom_layout() -> None:
    """The general v1.13 scales reduce to 1/(2L), 1/(4 kappa), 1/4 for plus and X, and a custom layout's
    controls mixed by the SITL's PX4 mixer give back the allocated thrusts."""
    from tiltlink.control.config import parse_config

    for path in CONFIGS:
        g = load_config(path).geometry
        assert normalizations.px4_v113_scales(g) == pytest.approx((1 / (2 * g.arm_length), 1 / (4 * g.kappa), 0.25))
    text = (
        CONFIGS[0]
        .read_text()
        .replace(
            'layout = "plus"',
            'layout = "custom"\npositions = [[0.19, 0.01], [0.0, 0.16], [-0.17, 0.0], [0.02, -0.18]]\n'
            'spin = ["cw", "ccw", "cw", "ccw"]',
        )
    )
    cfg = parse_config(text, "custom.toml")
    g = cfg.geometry
    out = _control_output(cfg, tilt_deg=5.0)
    cmds = outputs.OutputEncoder("torque-thrust", g).commands(out)
    rel = Px4Mixer(g.positions, g.spin, g.kappa, g.u_max).mix(np.array(cmds), airmode=2)
    assert np.allclose(rel * g.u_max, out.u, rtol=1e-9, atol=1e-9)


def test_the_rates_hold_goes_as_an_attitude_target_with_the_rates_ignored() -> None:
    """The safety gate's hold in rates output: SET_ATTITUDE_TARGET with a level attitude at the last heading and
    the rates ignored (type_mask 7), the same bytes on the fast path; other modes hold the last command."""
    from tiltlink.wire.mavlink import new_parser

    cfg = load_config(CONFIGS[0])
    enc = outputs.OutputEncoder("rates", cfg.geometry)
    last = (0.3, -0.2, 0.5, 0.6)
    q_flu_nwu = (math.cos(0.3), 0.0, 0.0, math.sin(0.3))  # yaw 0.6 rad left of north, level
    hold = enc.hold(last, q_flu_nwu, cfg.hover_thrust)
    hover = cfg.hover_thrust / enc.thrust_unit
    assert hold[:4] == (0.0, 0.0, 0.0, pytest.approx(min(0.6, hover * (1 + setpoints.HOLD_THRUST_BAND))))
    want = enc.message(hold, 1_000_000).pack(new_parser(255, 190))
    assert enc.packer.pack(enc.wire(hold, 1_000_000), 0, 255, 190) == want
    msg = new_parser(255, 190).decode(bytearray(want))
    assert msg.type_mask == outputs.ATTITUDE_TARGET_ATTITUDE_THRUST == 7
    assert tuple(msg.q) == pytest.approx((math.cos(0.3), 0.0, 0.0, -math.sin(0.3)), abs=1e-6)  # NED: yaw negated
    assert msg.thrust == pytest.approx(hold[3])
    for mode in ("motors", "torque-thrust"):
        other = outputs.OutputEncoder(mode, cfg.geometry)
        assert other.hold(other.idle(), q_flu_nwu, cfg.hover_thrust) == other.idle()
