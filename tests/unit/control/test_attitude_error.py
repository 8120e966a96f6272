"""Attitude errors (13), (14), (18), (20) and the split identity (19)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tiltlink.control import batch as vz
from tiltlink.control import quat
from tiltlink.control.attitude_error import attitude_error, rate_error, reduced_angle, split, yaw_angle

finite = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(finite, finite, finite, finite).filter(lambda q: quat.norm(q) > 1e-3).map(quat.normalize)
vecs = st.tuples(*(st.floats(-10.0, 10.0, allow_nan=False),) * 3)


def angle_between(a, b) -> float:
    c = sum(x * y for x, y in zip(a, b))
    s = np.linalg.norm(np.cross(a, b))
    return math.atan2(s, c)


@given(quats, quats)
def test_error_takes_current_to_desired(q, q_d):
    q_e = attitude_error(q, q_d)
    np.testing.assert_allclose(q_e, quat.mul(q_d, quat.inv(q)), atol=1e-12)
    np.testing.assert_allclose(quat.mul(q_e, q), q_d, atol=1e-12)  # (13) solved for q_d


@given(quats)
def test_split_identity_19_and_shape(q_e):
    red, yaw = split(q_e)
    np.testing.assert_allclose(quat.mul(yaw, red), q_e, atol=1e-12)  # (19)
    assert red[3] == 0.0 and red[0] >= 0.0  # shortest rotation about a body-xy axis
    assert yaw[1] == 0.0 and yaw[2] == 0.0
    assert abs(quat.norm(red) - 1.0) < 1e-12 and abs(quat.norm(yaw) - 1.0) < 1e-12


@given(quats, quats)
def test_split_angles_are_the_thrust_axis_angle_and_the_rest(q, q_d):
    q_e = attitude_error(q, q_d)
    red, _ = split(q_e)
    z_now = quat.rotate_inv(q, (0.0, 0.0, 1.0))  # inertial coordinates of the thrust axes
    z_des = quat.rotate_inv(q_d, (0.0, 0.0, 1.0))
    assert abs(reduced_angle(q_e) - angle_between(z_now, z_des)) < 1e-6
    assert abs(quat.angle(red) - reduced_angle(q_e)) < 1e-6
    # erratum 1: the desired z axis expressed in B is R(q_e)^-1 e_z = R(q_red)^-1 e_z
    np.testing.assert_allclose(quat.rotate_inv(q_e, (0, 0, 1)), quat.rotate_inv(red, (0, 0, 1)), atol=1e-9)


@given(quats)
def test_error_angles_are_sign_invariant(q_e):
    neg = tuple(-c for c in q_e)
    assert abs(reduced_angle(q_e) - reduced_angle(neg)) < 1e-12
    assert abs(yaw_angle(q_e) - yaw_angle(neg)) < 1e-12


def test_pure_yaw_and_pure_tilt():
    red, yaw = split(quat.from_yaw(1.0))
    np.testing.assert_allclose(red, quat.IDENTITY, atol=1e-15)
    assert abs(quat.angle(yaw) - 1.0) < 1e-12
    tilt = quat.from_axis_angle((1.0, 1.0, 0.0), 0.7)
    red, yaw = split(tilt)
    np.testing.assert_allclose(red, tilt, atol=1e-15)
    np.testing.assert_allclose(yaw, quat.IDENTITY, atol=1e-15)


def test_singularity_is_finite_and_deterministic():
    """q0 = q3 = 0 (thrust axis exactly reversed): q_yaw = I, q_red = q_e, and (19) still holds."""
    for q_e in ((0.0, 1.0, 0.0, 0.0), (0.0, 0.6, -0.8, 0.0), (-0.0, 0.0, 1.0, -0.0)):
        red, yaw = split(q_e)
        assert all(math.isfinite(c) for c in (*red, *yaw))
        assert yaw == (1.0, 0.0, 0.0, 0.0)
        np.testing.assert_allclose(quat.mul(yaw, red), q_e, atol=1e-15)
        assert split(q_e) == (red, yaw)
        assert abs(reduced_angle(q_e) - math.pi) < 1e-15
    # close to, but not at, the singularity: no underflow or overflow, still unit and (19)
    for tiny in (quat.normalize((1e-200, 1.0, 0.0, 1e-200)), (0.0, 0.0, 1.0, 2.225073858507e-311)):
        red, yaw = split(tiny)
        assert abs(quat.norm(yaw) - 1.0) < 1e-12 and abs(quat.norm(red) - 1.0) < 1e-12
        np.testing.assert_allclose(quat.mul(yaw, red), tiny, atol=1e-12)


@given(quats, vecs, vecs)
def test_rate_error_uses_desired_rate_in_body(q_e, w, w_d):
    w_e = rate_error(q_e, w, w_d)
    w_bar = np.array(quat.rotmat(q_e)).T @ np.array(w_d)  # R(q_e)^-1 ω_d
    np.testing.assert_allclose(w_e, w_bar - np.array(w), atol=1e-9)


@pytest.mark.parametrize("impl", ["scalar", "batch"])
@pytest.mark.parametrize("q_e", [(5e-324, 0.0, 1.0, 5e-324), (1e-323, 0.0, 1.0, 5e-324), (3e-320, 0.0, 1.0, 2e-320)])
def test_split_stays_unit_when_q0_q3_are_subnormal(impl, q_e):
    """Found by hypothesis: with a subnormal hypot(q0, q3), q0/s and q3/s were not unit (norm sqrt(2))."""
    if impl == "scalar":
        red, yaw = split(q_e)
    else:
        r, y = vz.split(np.array([q_e]))
        red, yaw = tuple(r[0]), tuple(y[0])
    assert abs(quat.norm(yaw) - 1.0) < 1e-12 and abs(quat.norm(red) - 1.0) < 1e-12
    np.testing.assert_allclose(quat.mul(yaw, red), q_e, atol=1e-12)  # (19)
