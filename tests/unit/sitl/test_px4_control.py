"""The SITL's PX4 controllers and their config: attitude control (small errors, tilt first), rate control (sign,
integrator, gains scaled to the inertia), position hold, the ``[autopilot]`` table of a vehicle file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from sitl.autopilot import AutopilotConfig, load_vehicle_with_autopilot, parse_autopilot_table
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
from sitl.px4.mixer import Px4Mixer
from tests.harness.paths import ROOT
from tiltlink.wire.vehicle_config import ConfigError

SIH = ROOT / "configs" / "sih_quadx.toml"
HB = ROOT / "configs" / "hummingbird.toml"


# -- mixer --------------------------------------------------------------------------------------------------
def _mixer(path: Path) -> tuple[Px4Mixer, object]:
    v = load_vehicle(path)
    return Px4Mixer(v.positions, v.spin, v.kappa, v.u_max), v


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
