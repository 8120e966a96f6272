"""Pure parts of the SITL's PX4 autopilot role: modes/commander, v1.13 mixer, attitude/rate control, config."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.autopilot import AutopilotConfig, AutopilotCore, load_vehicle_with_autopilot, parse_autopilot_table
from sitl.config import load_vehicle
from sitl.px4 import modes as pm
from sitl.px4.control import (
    AttitudeControl,
    AttitudeGains,
    PositionHold,
    RateControl,
    RateGains,
    body_z_to_attitude,
    dcm_z,
    quat_mul,
    scaled_rate_gains,
)
from sitl.px4.mixer import Px4Mixer, command_from_relative_thrust
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.vehicle_config import ConfigError

SIH = ROOT / "configs" / "sih_quadx.toml"
HB = ROOT / "configs" / "hummingbird.toml"


# -- modes --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("mode", "armed", "base", "custom"),
    [
        (pm.AUTO_LOITER, False, 29, 0x03040000),
        (pm.POSCTL, False, 81, 0x00030000),
        (pm.OFFBOARD, False, 1, 0x00060000),
        (pm.OFFBOARD, True, 129, 0x00060000),
        (pm.AUTO_RTL, True, 157, 0x05040000),
        (pm.AUTO_LAND, False, 29, 0x06040000),
    ],
)
def test_heartbeat_fields_match_px4_observed(mode: pm.Mode, armed: bool, base: int, custom: int) -> None:
    assert pm.base_mode(mode, armed) == base
    assert pm.custom_mode(mode) == custom
    assert pm.mode_from_custom(custom) == mode


def test_mode_names_agree_with_pymavlink() -> None:
    from tiltlink.wire.mavlink import mavutil

    for mode, name in [(pm.OFFBOARD, "OFFBOARD"), (pm.AUTO_LOITER, "LOITER"), (pm.AUTO_RTL, "RTL"),
                       (pm.AUTO_LAND, "LAND"), (pm.POSCTL, "POSCTL")]:  # fmt: skip
        assert mavutil.interpret_px4_mode(pm.base_mode(mode, False), pm.custom_mode(mode)) == name


def _streaming(c: pm.Commander, t0: float, t1: float, hz: float = 50.0) -> None:
    t = t0
    while t <= t1:
        c.setpoint(t)
        c.update(t, landed=True)
        t += 1.0 / hz


def test_commander_offboard_handshake_as_observed() -> None:
    c = pm.Commander()
    assert c.heartbeat(0.0) == (29, 0x03040000, 3)
    # OFFBOARD while disarmed without setpoints: accepted, but not ready (status 0) and arming refused
    assert c.set_mode(pm.OFFBOARD, 0.0) == pm.ACCEPTED
    assert c.heartbeat(0.0) == (1, 0x00060000, 0)
    assert c.arm(0.1, landed=True) == pm.TEMPORARILY_REJECTED
    assert any("Arming denied" in text for _, text in c.texts)
    # setpoints streaming for 1.2 s: ready, arming accepted, armed OFFBOARD 129 / active
    _streaming(c, 1.0, 2.2)
    assert c.heartbeat(2.2) == (1, 0x00060000, 3)
    assert c.arm(2.2, landed=True) == pm.ACCEPTED
    assert c.heartbeat(2.2) == (129, 0x00060000, 4)
    # fly; then setpoints stop at 3.0: at 3.0 + COM_OF_LOSS_T + 1 s nothing yet, just after: RTL, critical
    c.setpoint(3.0)
    c.update(3.0, landed=False)
    c.update(5.0, landed=False)
    assert c.mode == pm.OFFBOARD
    c.update(5.01, landed=False)
    assert c.heartbeat(5.01) == (157, 0x05040000, 5)
    assert any("Failsafe" in text for _, text in c.texts)
    # the RTL lands: 2 s after touchdown the commander disarms, back to rest
    c.update(10.0, landed=True)
    assert c.armed
    c.update(12.0, landed=True)
    assert not c.armed
    assert c.heartbeat(12.0) == (29, 0x03040000, 3)


def test_offboard_rejected_while_armed_without_stream() -> None:
    c = pm.Commander()
    assert c.arm(0.0, landed=True) == pm.ACCEPTED  # in AUTO.LOITER
    assert c.set_mode(pm.OFFBOARD, 0.5) == pm.TEMPORARILY_REJECTED
    assert c.mode == pm.AUTO_LOITER
    c.setpoint(0.6)
    assert c.set_mode(pm.OFFBOARD, 0.7) == pm.ACCEPTED


def test_unsupported_mode_is_rejected() -> None:
    c = pm.Commander()
    assert c.set_mode(pm.Mode(pm.MAIN_MANUAL), 0.0) == pm.TEMPORARILY_REJECTED
    assert c.mode == pm.AUTO_LOITER


def test_auto_disarm_after_10_s_landed_and_not_before() -> None:
    c = pm.Commander()
    c.arm(0.0, landed=True)
    c.update(9.9, landed=True)
    assert c.armed
    c.update(10.0, landed=True)
    assert not c.armed
    assert any("auto preflight" in text for _, text in c.texts)


def test_disarm_denied_in_air_unless_forced() -> None:
    c = pm.Commander()
    c.arm(0.0, landed=True)
    c.update(1.0, landed=False)
    assert c.disarm(1.0, landed=False) == pm.TEMPORARILY_REJECTED
    assert c.armed
    assert c.disarm(1.0, landed=False, forced=True) == pm.ACCEPTED
    assert not c.armed


@pytest.mark.parametrize(
    ("action", "mode", "armed"),
    [
        (pm.FailsafeAction.HOLD, pm.AUTO_LOITER, True),
        (pm.FailsafeAction.LAND, pm.AUTO_LAND, True),
        (pm.FailsafeAction.DISARM, pm.AUTO_LOITER, False),
        (pm.FailsafeAction.RTL, pm.AUTO_RTL, True),
    ],
)
def test_failsafe_actions_and_custom_timeout(action: pm.FailsafeAction, mode: pm.Mode, armed: bool) -> None:
    c = pm.Commander(pm.CommanderParams(offboard_loss_timeout=0.3, failsafe=action))
    c.setpoint(0.0)
    c.set_mode(pm.OFFBOARD, 0.0)
    c.arm(0.0, landed=True)
    c.update(0.1, landed=False)
    c.update(0.31, landed=False)  # past COM_OF_LOSS_T: no longer available, but no switch yet (as PX4)
    assert c.mode == pm.OFFBOARD and not c.offboard_alive(0.31) and not c.failsafe_active
    c.update(1.29, landed=False)
    assert c.mode == pm.OFFBOARD
    c.update(1.31, landed=False)  # COM_OF_LOSS_T + the observed 1 s switch delay
    assert c.mode == mode
    assert c.armed is armed
    if armed:
        assert c.heartbeat(1.31)[2] == pm.STATE_CRITICAL


def _armed_offboard(now: float = 0.0) -> pm.Commander:
    c = pm.Commander()  # COM_OF_LOSS_T 1.0, as in px4-observed.md
    c.setpoint(now)
    c.set_mode(pm.OFFBOARD, now)
    c.arm(now, landed=True)
    c.update(now + 0.01, landed=False)
    c.texts.clear()
    return c


@pytest.mark.parametrize("gap", [1.5, 1.9])
def test_a_setpoint_gap_under_2_s_leaves_no_trace(gap: float) -> None:
    """PX4 tolerated gaps of 1.5 s and 1.9 s: no heartbeat change, no failsafe, no STATUSTEXT, nothing latched."""
    c = _armed_offboard()
    before = c.heartbeat(0.0)
    t = 0.0
    while t < gap:
        t = round(t + 0.004, 6)
        c.update(t, landed=False)
        assert c.heartbeat(t) == before
    c.setpoint(gap)
    for k in range(1, 1000):  # then setpoints again at 250 Hz for 4 s
        t = gap + k * 0.004
        c.setpoint(t)
        c.update(t, landed=False)
    assert c.mode == pm.OFFBOARD and c.armed and not c.failsafe_active
    assert c.heartbeat(t) == before == (129, 0x00060000, pm.STATE_ACTIVE)
    assert c.texts == []


def test_a_stop_switches_once_2_s_after_the_last_setpoint() -> None:
    c = _armed_offboard()
    switched = []
    for k in range(1, 1000):
        t = k * 0.004
        c.update(t, landed=False)
        if c.mode != pm.OFFBOARD and not switched:
            switched.append(t)
    assert switched and switched[0] == pytest.approx(2.0, abs=0.005)
    assert c.heartbeat(4.0) == (157, 0x05040000, pm.STATE_CRITICAL)
    assert sum("Failsafe" in text for _, text in c.texts) == 1


# -- mixer --------------------------------------------------------------------------------------------------
def _mixer(path: Path) -> tuple[Px4Mixer, object]:
    v = load_vehicle(path)
    return Px4Mixer(v.positions, v.spin, v.kappa, v.u_max), v


def test_quad_x_and_plus_tables_are_px4s() -> None:
    mx, _ = _mixer(SIH)
    s = math.sqrt(0.5)
    quad_x = np.array([[-s, s, 1, 1], [s, -s, 1, 1], [s, s, -1, 1], [-s, -s, -1, 1]])
    np.testing.assert_allclose(mx.matrix, quad_x, atol=1e-12)
    mp, v = _mixer(HB)
    # hummingbird order: front cw, left ccw, rear cw, right ccw
    quad_plus = np.array([[0, 1, -1, 1], [1, 0, 1, 1], [0, -1, -1, 1], [-1, 0, 1, 1]])
    np.testing.assert_allclose(mp.matrix, quad_plus, atol=1e-12)
    np.testing.assert_allclose(mp.scales, [1 / (2 * v.arm_length)] * 2 + [1 / (4 * v.kappa), 0.25])


@settings(max_examples=60, deadline=None)
@given(tx=st.floats(-0.3, 0.3), ty=st.floats(-0.3, 0.3), tz=st.floats(-0.05, 0.05), f=st.floats(6.0, 14.0))
def test_documented_normalization_reproduces_the_wrench(tx: float, ty: float, tz: float, f: float) -> None:
    """roll = tau_x/(2 L T_max) ... : when no rotor saturates, the mixed thrusts give back the FRD wrench."""
    mx, v = _mixer(SIH)
    L, tmax, k = v.arm_length, v.u_max, v.kappa
    controls = np.array([tx / (2 * L * tmax), ty / (2 * L * tmax), tz / (4 * k * tmax), f / (4 * tmax)])
    # atol: hypothesis finds subnormal torques (5e-324), where one rounding is a 50 % relative difference
    np.testing.assert_allclose(mx.controls_from_wrench([tx, ty, tz, f]), controls, atol=1e-15)
    u = mx.mix(controls, airmode=2)
    if np.all(u > 1e-9) and np.all(u < 1 - 1e-9):
        np.testing.assert_allclose(mx.effectiveness @ (u * tmax), [tx, ty, tz, f], atol=1e-9)


def test_airmode0_reduces_thrust_to_keep_roll_at_full_throttle() -> None:
    mx, _ = _mixer(SIH)
    u = mx.mix(np.array([0.3, 0.0, 0.0, 0.95]), airmode=0)
    assert u.max() <= 1.0 + 1e-12 and u.min() >= 0.0
    roll_out = float(mx.effectiveness[0] @ u) * mx.scales[0]  # normalized roll delivered
    assert roll_out == pytest.approx(0.3, abs=1e-9)
    assert float(np.mean(u)) < 0.95  # thrust gave way


def test_airmode0_does_not_raise_thrust_but_airmode1_does() -> None:
    mx, _ = _mixer(SIH)
    c = np.array([0.4, 0.0, 0.0, 0.05])
    u0, u1 = mx.mix(c, airmode=0), mx.mix(c, airmode=1)
    assert float(np.mean(u0)) <= 0.05 + 1e-12
    assert float(np.mean(u1)) > 0.05
    roll1 = float(mx.effectiveness[0] @ u1) * mx.scales[0]
    roll0 = float(mx.effectiveness[0] @ u0) * mx.scales[0]
    assert roll1 == pytest.approx(0.4, abs=1e-9)
    assert roll0 < 0.4 - 1e-3


def test_yaw_gives_way_before_roll() -> None:
    mx, _ = _mixer(SIH)
    u = mx.mix(np.array([0.4, 0.0, 0.8, 0.5]), airmode=0)
    w = mx.effectiveness @ u * mx.scales / mx.u_max * mx.u_max  # normalized (roll, pitch, yaw, thrust)
    assert w[0] == pytest.approx(0.4, abs=1e-6)
    assert 0.0 < w[2] < 0.8


def test_thrust_curve_inverse() -> None:
    for f in (0.0, 0.3, 1.0):
        for rel in (0.0, 0.1, 0.5, 0.9, 1.0):
            c = command_from_relative_thrust(rel, f)
            assert f * c * c + (1 - f) * c == pytest.approx(rel, abs=1e-12)


# -- control ------------------------------------------------------------------------------------------------
def _q_axis(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(math.sin(angle / 2) * a)])


def test_attitude_control_small_errors() -> None:
    ac = AttitudeControl()
    q = np.array([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(ac.update(q, q), 0.0, atol=1e-12)
    r = ac.update(q, _q_axis((1, 0, 0), 0.05))
    assert r[0] == pytest.approx(6.5 * 2 * math.sin(0.025), rel=1e-6)
    assert abs(r[1]) < 1e-9 and abs(r[2]) < 1e-9
    # pure yaw error: the weight cancels in the gain (P / w) * (w-scaled error)
    y = ac.update(q, _q_axis((0, 0, 1), 0.1))
    assert y[2] == pytest.approx(2.8 / 0.4 * 2 * math.sin(0.4 * 0.05), rel=1e-6)
    # large errors are rate limited
    big = ac.update(q, _q_axis((1, 0, 0), 2.5))
    assert big[0] == pytest.approx(math.radians(220.0))


def test_attitude_control_prioritizes_tilt() -> None:
    """A combined tilt + yaw error still commands the whole tilt."""
    ac = AttitudeControl(AttitudeGains(p=(1.0, 1.0, 1.0), yaw_weight=0.4))
    qd = quat_mul(_q_axis((0, 0, 1), 0.8), _q_axis((1, 0, 0), 0.3))
    r = ac.update(np.array([1.0, 0.0, 0.0, 0.0]), qd)
    # the tilt error is commanded in full (|2 sin(0.3 / 2)|), whatever the yaw error
    assert math.hypot(r[0], r[1]) == pytest.approx(2 * math.sin(0.15), rel=0.05)


def test_rate_control_sign_and_integrator() -> None:
    rc = RateControl(RateGains())
    t = rc.update(np.zeros(3), np.array([0.5, -0.5, 0.2]), 0.001, landed=False)
    assert t[0] > 0 and t[1] < 0 and t[2] > 0
    for _ in range(1000):
        rc.update(np.zeros(3), np.array([0.5, 0.0, 0.0]), 0.001, landed=False)
    assert 0.0 < rc.integral[0] <= 0.3
    rc.update(np.zeros(3), np.array([0.5, 0.0, 0.0]), 0.001, landed=True)
    assert rc.integral[0] == 0.0


def test_rate_gains_scale_to_inertia() -> None:
    mx, v = _mixer(SIH)
    g = scaled_rate_gains(v.inertia, mx.torque_authority(), RateGains())
    np.testing.assert_allclose(g.p, RateGains().p)  # PX4's defaults are for the SIH quad-x
    mh, vh = _mixer(HB)
    gh = scaled_rate_gains(vh.inertia, mh.torque_authority(), RateGains())
    # same angular acceleration per rad/s of error on both vehicles
    acc_sih = np.array(g.p) * mx.torque_authority() / np.array(v.inertia)
    acc_hb = np.array(gh.p) * mh.torque_authority() / np.array(vh.inertia)
    np.testing.assert_allclose(acc_hb, acc_sih)


def test_position_hold_hover_and_tilt() -> None:
    ph = PositionHold(mass=1.0, gravity=9.81, max_total_thrust=20.0)
    q, thrust = ph.update(np.zeros(3), np.zeros(3), np.zeros(3), 0.0, 0.01)
    assert thrust == pytest.approx(9.81 / 20.0, rel=1e-3)
    np.testing.assert_allclose(dcm_z(q), [0, 0, 1], atol=1e-9)
    q, _ = ph.update(np.zeros(3), np.zeros(3), np.array([10.0, 0.0, 0.0]), 0.0, 0.01)
    assert dcm_z(q)[0] < -0.1  # body z tilts back: thrust (along -z) points north
    q = body_z_to_attitude(np.array([0.0, 0.0, 1.0]), 1.0)
    assert 2 * math.atan2(q[3], q[0]) == pytest.approx(1.0)


# -- config -------------------------------------------------------------------------------------------------
def test_autopilot_table_parsing_and_errors(tmp_path: Path) -> None:
    cfg = parse_autopilot_table(
        {"com_of_loss_t": 0.5, "failsafe": "land", "airmode": 2, "rates": {"attitude": 20}, "att_p": [4, 4, 2]}
    )
    assert cfg.commander.offboard_loss_timeout == 0.5
    assert cfg.commander.failsafe is pm.FailsafeAction.LAND
    assert cfg.airmode == 2 and cfg.rates_hz[30] == 20 and cfg.attitude.p == (4.0, 4.0, 2.0)
    for bad in ({"failsafe": "explode"}, {"airmode": 3}, {"nope": 1}, {"rates": {"foo": 1}}, {"att_p": [1, 2]}):
        with pytest.raises(ConfigError):
            parse_autopilot_table(bad)
    assert parse_autopilot_table({}) == AutopilotConfig()


def test_vehicle_file_with_autopilot_table(tmp_path: Path) -> None:
    text = (  # the hummingbird file has no [sim.autopilot] table of its own (the SIH file has)
        HB.read_text()
        + '\n[sim.autopilot]\ncom_of_loss_t = 0.4\nfailsafe = "hold"\n\n[sim.autopilot.rates]\nodometry = 10\n'
    )
    path = tmp_path / "v.toml"
    path.write_text(text)
    params, ap = load_vehicle_with_autopilot(path)
    assert params.mass == load_vehicle_with_autopilot(HB)[0].mass and params.n_rotors == 4
    assert ap.commander.offboard_loss_timeout == 0.4
    assert ap.commander.failsafe is pm.FailsafeAction.HOLD
    assert ap.rates_hz[331] == 10


# -- built-in failsafe behaviours, in process (AutopilotCore without sockets) --------------------------------
class _Sink:
    def write(self, buf: bytes) -> None:
        pass


def _core(failsafe: str) -> tuple[AutopilotCore, Callable[[Any], None]]:

    params, ap = load_vehicle_with_autopilot(SIH)
    ap = AutopilotConfig(ap.attitude, ap.rate, ap.scale_rate_gains, ap.airmode,
                         pm.CommanderParams(failsafe=pm.FailsafeAction(failsafe)), ap.rates_hz)  # fmt: skip
    core = AutopilotCore(params, mavlink.MAVLink(_Sink(), 1, 1), "px4-1.14", ap)
    enc, dec = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None)

    def send(msg: Any) -> None:
        core.handle(dec.parse_buffer(msg.pack(enc))[0])

    return core, send


def _fly_out_and_lose(failsafe: str) -> AutopilotCore:
    """Climb and drift sideways on attitude setpoints, then stop sending: returns the core."""

    core, send = _core(failsafe)
    h = core.hover_thrust
    rates = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, h * 1.3)
    send(rates)
    send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
    send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(300):
        send(rates)
        core.tick()
    a = math.radians(15.0)
    tilt = mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, 7, [math.cos(a / 2), math.sin(a / 2), 0, 0], 0, 0, 0, h / math.cos(a)
    )
    for _ in range(300):
        send(tilt)
        core.tick()
    assert core.vehicle.state.p[1] < -0.5  # drifted east (paper y is west)
    return core


@pytest.mark.e2e
def test_hold_failsafe_brakes_and_holds_altitude() -> None:
    core = _fly_out_and_lose("hold")
    core.advance(6.0)  # the switch at 2.0 s, then PX4's MPC gains settle in about 4 s
    assert core.commander.mode == pm.AUTO_LOITER and core.commander.armed
    p0 = core.vehicle.state.p
    core.advance(2.0)
    st = core.vehicle.state
    assert np.linalg.norm(st.p - p0) < 0.1 and np.linalg.norm(st.v) < 0.05
    assert st.p[2] > 2.0


@pytest.mark.e2e
def test_rtl_failsafe_returns_lands_and_disarms() -> None:
    core = _fly_out_and_lose("rtl")
    core.advance(2.1)  # the switch comes 2 s after the last setpoint (COM_OF_LOSS_T 1 s + 1 s, as PX4)
    assert core.commander.mode == pm.AUTO_RTL
    assert core.commander.heartbeat(core.t) == (157, 0x05040000, 5)
    for _ in range(30):
        core.advance(1.0)
        if not core.commander.armed:
            break
    assert not core.commander.armed
    st = core.vehicle.state
    assert core.vehicle.landed and np.linalg.norm(st.p[:2]) < 0.5
    assert all(math.isfinite(x) for x in (*st.p, *st.v, *st.q, *st.w))


_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from([0.0, 1.0, -1.0, 1e38, -1e38, 3.0e-39]),
)


@settings(max_examples=25, deadline=None)
@given(
    mask=st.integers(0, 255),
    q=st.lists(_floats, min_size=4, max_size=4),
    rates=st.lists(_floats, min_size=3, max_size=3),
    thrust=_floats,
    controls=st.lists(_floats, min_size=4, max_size=4),
    cmd=st.sampled_from([20, 21, 176, 400, 510, 511, 512, 520, 31999]),
    params=st.lists(_floats, min_size=4, max_size=4),
)
def test_hostile_fields_never_crash_nor_make_a_nan_state(
    mask: int, q: list[float], rates: list[float], thrust: float, controls: list[float], cmd: int, params: list[float]
) -> None:
    core, send = _core("rtl")
    core.profile = "px4-1.13"
    good = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.6)
    send(good)
    send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
    send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(5):
        send(good)
        core.tick()
    send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *params, 0, 0, 0))
    for _ in range(10):
        send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust))
        core.tick()
        send(mavlink.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [*controls, 0, 0, 0, 0]))
        core.tick()
    st_ = core.vehicle.state
    assert all(math.isfinite(x) for x in (*st_.p, *st_.v, *st_.q, *st_.w, *st_.u))
    assert all(math.isfinite(x) for x in core.rotor_thrust)
    assert not [k for k in core.counters if k.startswith("message that could not be handled")]
