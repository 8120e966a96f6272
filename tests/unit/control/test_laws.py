"""The attitude laws (21)-(23), (35) and the gain design (36)-(38)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tests.harness.attitude_sim import CFG, simulate_attitude
from tiltlink.control import quat
from tiltlink.control.attitude_error import attitude_error, split
from tiltlink.control.laws import AttitudeGains, conventional, rate_setpoint, tilt_prioritized, tilt_prioritized_terms

G, J = CFG.attitude, CFG.inertia
finite = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(finite, finite, finite, finite).filter(lambda q: quat.norm(q) > 1e-3).map(quat.normalize)
vecs = st.tuples(*(st.floats(-5.0, 5.0, allow_nan=False),) * 3)


def test_table_one_gains_load_as_given_and_match_37_38():
    assert G == AttitudeGains(3.286, 0.230, 0.197, 0.046)
    s_xy, z_xy, s_z, z_z = G.time_constants(J)
    assert s_xy == pytest.approx(0.0374, abs=2e-4) and z_xy == pytest.approx(1.87, abs=0.01)
    assert s_z == pytest.approx(0.216, abs=1e-3) and z_z == pytest.approx(1.08, abs=0.01)
    back = AttitudeGains.from_time_constants(J, s_xy, z_xy, s_z, z_z)
    for a, b in zip((back.kp_xy, back.kd_xy, back.kp_z, back.kd_z), (3.286, 0.230, 0.197, 0.046)):
        assert a == pytest.approx(b, rel=1e-12)


def test_gains_reject_non_positive():
    with pytest.raises(ValueError, match="kd_z"):
        AttitudeGains(1.0, 1.0, 1.0, 0.0)


def test_tilt_law_by_hand():
    """A pure tilt error about body x at rest: τ = k_p,xy q~_red (only x), no yaw term."""
    q_d = quat.from_axis_angle((1.0, 0.0, 0.0), 0.5)
    tau = tilt_prioritized(quat.IDENTITY, (0, 0, 0), q_d, (0, 0, 0), (0, 0, 0), G, J)
    np.testing.assert_allclose(tau, (G.kp_xy * math.sin(0.25), 0.0, 0.0), atol=1e-15)
    # a pure yaw error gives only τz = k_p,z sin(ψ/2)
    tau = tilt_prioritized(quat.IDENTITY, (0, 0, 0), quat.from_yaw(1.0), (0, 0, 0), (0, 0, 0), G, J)
    np.testing.assert_allclose(tau, (0.0, 0.0, G.kp_z * math.sin(0.5)), atol=1e-15)


@given(quats, quats, vecs, vecs, vecs)
def test_laws_against_the_printed_formulas(q, q_d, w, w_d, dw_d):
    q_e = attitude_error(q, q_d)
    red, yaw = split(q_e)
    sgn = 1.0 if q_e[0] >= 0 else -1.0
    w_e = np.array(quat.rotmat(q_e)).T @ np.array(w_d) - np.array(w)
    jw = np.array(J) * np.array(w)
    ff = np.array(J) * np.array(dw_d) - np.cross(jw, w)  # (23)
    kd = np.array([G.kd_xy, G.kd_xy, G.kd_z])
    expected = G.kp_xy * np.array(red[1:]) + G.kp_z * sgn * np.array(yaw[1:]) + kd * w_e + ff  # (21)
    np.testing.assert_allclose(tilt_prioritized(q, w, q_d, w_d, dw_d, G, J), expected, atol=1e-9)
    kp = np.array([G.kp_xy, G.kp_xy, G.kp_z])
    expected = sgn * kp * np.array(q_e[1:]) + kd * w_e + ff  # (35)
    np.testing.assert_allclose(conventional(q, w, q_d, w_d, dw_d, G, J), expected, atol=1e-9)


@given(quats, quats, vecs, vecs)
def test_laws_agree_for_small_errors_and_are_sign_invariant(q, q_d, w, w_d):
    """Same gains, so for small errors (35) and (21) coincide to first order; ±q_d is the same attitude."""
    neg = tuple(-c for c in q_d)
    np.testing.assert_allclose(
        tilt_prioritized(q, w, q_d, w_d, (0, 0, 0), G, J), tilt_prioritized(q, w, neg, w_d, (0, 0, 0), G, J), atol=1e-9
    )
    small = quat.mul(quat.from_axis_angle((0.3, -0.5, 0.8), 1e-4), q)
    a = tilt_prioritized(q, (0, 0, 0), small, (0, 0, 0), (0, 0, 0), G, J)
    b = conventional(q, (0, 0, 0), small, (0, 0, 0), (0, 0, 0), G, J)
    np.testing.assert_allclose(a, b, atol=1e-8)


def test_rate_setpoint_reproduces_the_torque_through_a_kd_rate_loop():
    q = quat.normalize((0.9, 0.2, -0.1, 0.3))
    w = (0.3, -0.2, 0.5)
    res = tilt_prioritized_terms(q, w, quat.IDENTITY, (0.1, 0.0, 0.2), (0, 0, 0), G, J)
    w_sp = rate_setpoint(res, w, G)
    kd = (G.kd_xy, G.kd_xy, G.kd_z)
    jw = np.array(J) * np.array(w)
    tau_rate_loop = np.array(kd) * (np.array(w_sp) - np.array(w)) - np.cross(jw, w)
    np.testing.assert_allclose(tau_rate_loop, res.tau, atol=1e-12)


def test_small_error_response_is_the_second_order_design():
    """(36)-(38): a small tilt error about x decays like σ² φ̈ + 2ζσ φ̇ + φ = 0 (Table I: σ, ζ)."""
    phi0 = 1e-3
    run = simulate_attitude(tilt_prioritized, quat.from_axis_angle((1.0, 0.0, 0.0), phi0), T=0.3)
    s, z, _, _ = G.time_constants(J)
    # overdamped second-order solution for φ(0) = φ0, φ̇(0) = 0
    r = math.sqrt(z * z - 1.0)
    l1, l2 = (-z + r) / s, (-z - r) / s
    t = run[:, 0]
    expected = phi0 * (l2 * np.exp(l1 * t) - l1 * np.exp(l2 * t)) / (l2 - l1)
    np.testing.assert_allclose(run[:, 1], expected, atol=2e-3 * phi0)
