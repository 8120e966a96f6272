"""The attitude laws (21)-(23), (35) and the gain design (36)-(38)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tiltlink.control import quat
from tiltlink.control.attitude_error import attitude_error, reduced_angle, split, yaw_angle
from tiltlink.control.config import load_config
from tiltlink.control.laws import AttitudeGains, conventional, rate_setpoint, tilt_prioritized, tilt_prioritized_terms
from tiltlink.control.reference import FIG4_ERROR

CFG = load_config("configs/hummingbird.toml")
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


def simulate_attitude(law, q_e0, T=2.0, dt=5e-4, exact=False, tz0=False):
    """Rest-to-rest reorientation with (11)-(12), no saturation (as Fig. 4/5); returns (t, red, yaw) series."""
    q_d = quat.IDENTITY
    q = quat.inv(q_e0)  # q_e = q_d ⊗ q⁻¹ = q_e0
    w = np.zeros(3)
    Jv = np.array(J)
    out = []

    def f(qq, ww):
        tau = np.array(law(qq, tuple(ww), q_d, (0, 0, 0), (0, 0, 0), G, J, exact))
        if tz0:
            tau[2] = 0.0
        dw = (np.cross(Jv * ww, ww) + tau) / Jv  # (12)
        return np.array(quat.derivative(qq, tuple(ww))), dw

    for i in range(int(T / dt)):
        q_e = attitude_error(q, q_d)
        out.append((i * dt, reduced_angle(q_e), yaw_angle(q_e)))
        qa = np.array(q)
        k1q, k1w = f(q, w)
        k2q, k2w = f(tuple(qa + 0.5 * dt * k1q), w + 0.5 * dt * k1w)
        k3q, k3w = f(tuple(qa + 0.5 * dt * k2q), w + 0.5 * dt * k2w)
        k4q, k4w = f(tuple(qa + dt * k3q), w + dt * k3w)
        q = quat.normalize(tuple(qa + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)))
        w = w + dt / 6 * (k1w + 2 * k2w + 2 * k3w + k4w)
    return np.array(out)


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


@pytest.mark.e2e
def test_fig4_reduced_attitude_converges_faster_with_the_tilt_law():
    tilt = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=1.5)
    conv = simulate_attitude(conventional, FIG4_ERROR, T=1.5)

    def settle(series, deg):
        above = np.nonzero(series > math.radians(deg))[0]
        return (above[-1] + 1) * 5e-4 if len(above) else 0.0

    assert tilt[-1, 1] < math.radians(0.01)  # the reduced attitude error converges
    assert settle(tilt[:, 1], 5.0) < settle(conv[:, 1], 5.0)  # ... faster (Fig. 4)
    assert settle(tilt[:, 2], 5.0) > settle(conv[:, 2], 5.0)  # ... at the cost of a slower yaw


@pytest.mark.e2e
def test_exact_option_decouples_the_reduced_attitude_from_the_yaw_torque():
    """Fig. 5 / erratum 5: with τz = 0 the printed law moves φ_red slightly; the exact option not at all."""
    ref = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6)
    tz0 = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6, tz0=True)
    printed = np.max(np.abs(ref[:, 1] - tz0[:, 1]))
    ref_x = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6, exact=True)
    tz0_x = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6, exact=True, tz0=True)
    exact = np.max(np.abs(ref_x[:, 1] - tz0_x[:, 1]))
    conv = np.max(
        np.abs(
            simulate_attitude(conventional, FIG4_ERROR, T=0.6)[:, 1]
            - simulate_attitude(conventional, FIG4_ERROR, T=0.6, tz0=True)[:, 1]
        )
    )
    assert math.degrees(printed) < 0.2  # about 0.02° (paper-notes)
    assert math.degrees(exact) < 1e-6
    assert math.degrees(conv) > 2.0  # about 5° for the conventional law
