"""Quaternion conventions of Sec. II, checked against numpy's standard Hamilton algebra."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tiltlink.control import quat

finite = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(finite, finite, finite, finite).filter(lambda q: quat.norm(q) > 1e-3).map(quat.normalize)
vecs = st.tuples(*(st.floats(-10.0, 10.0, allow_nan=False),) * 3)


def ham(a, b):
    """Textbook Hamilton product."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


def active_matrix(q):
    """The usual active rotation matrix of a Hamilton quaternion (body -> world)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@given(quats, quats)
def test_product_is_reversed_hamilton(q, p):
    np.testing.assert_allclose(quat.mul(q, p), ham(p, q), atol=1e-12)
    np.testing.assert_allclose(quat.hamilton_mul(q, p), ham(q, p), atol=1e-12)


@given(quats, quats)
def test_unit_norm_preserved(q, p):
    assert abs(quat.norm(quat.mul(q, p)) - 1.0) < 1e-12
    assert abs(quat.norm(quat.inv(q)) - 1.0) < 1e-12


@given(quats, quats)
def test_rotation_matrix_is_a_homomorphism(q, p):
    lhs = np.array(quat.rotmat(quat.mul(q, p)))
    rhs = np.array(quat.rotmat(q)) @ np.array(quat.rotmat(p))
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


@given(quats, vecs)
def test_rotmat_is_transpose_of_active_hamilton(q, v):
    r = np.array(quat.rotmat(q))
    np.testing.assert_allclose(r, active_matrix(q).T, atol=1e-12)
    np.testing.assert_allclose(quat.rotate(q, v), r @ np.array(v), atol=1e-10)
    np.testing.assert_allclose(quat.rotate_inv(q, quat.rotate(q, v)), v, atol=1e-10)


@given(quats)
def test_inverse(q):
    np.testing.assert_allclose(quat.mul(q, quat.inv(q)), quat.IDENTITY, atol=1e-12)
    np.testing.assert_allclose(quat.mul(quat.inv(q), q), quat.IDENTITY, atol=1e-12)


@given(quats, vecs)
@settings(max_examples=50)
def test_kinematics_is_half_q_times_omega_hamilton(q, w):
    """(11) equals q̇ = ½ q ⊗_H (0, ω) and integrates to q ⊗_H exp(ω dt / 2)."""
    expected = tuple(0.5 * c for c in ham(q, (0.0, *w)))
    np.testing.assert_allclose(quat.derivative(q, w), expected, atol=1e-12)


def test_kinematics_integrates_to_the_body_rotation():
    q = quat.normalize((0.9, 0.1, -0.3, 0.2))
    w = (0.4, -1.1, 2.0)
    dt = 1e-4
    x = q
    for _ in range(10000):  # 1 s, RK4
        k1 = quat.derivative(x, w)
        k2 = quat.derivative(tuple(a + 0.5 * dt * b for a, b in zip(x, k1)), w)
        k3 = quat.derivative(tuple(a + 0.5 * dt * b for a, b in zip(x, k2)), w)
        k4 = quat.derivative(tuple(a + dt * b for a, b in zip(x, k3)), w)
        x = tuple(a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4))
    n = math.sqrt(sum(c * c for c in w))
    body_step = quat.from_axis_angle(tuple(c / n for c in w), n * 1.0)
    np.testing.assert_allclose(x, ham(q, body_step), atol=1e-9)


@given(st.floats(-3.0, 3.0), vecs.filter(lambda v: quat.norm((0.0, *v)) > 1e-3))
def test_axis_angle_round_trip(angle, axis):
    q = quat.from_axis_angle(axis, angle)
    assert abs(quat.norm(q) - 1.0) < 1e-12
    (a, phi) = quat.to_axis_angle(q)
    back = quat.from_axis_angle(a, phi)
    np.testing.assert_allclose(back, q, atol=1e-9)
    assert abs(quat.angle(q) - abs(angle)) < 1e-9


def test_yaw_helpers_and_hamilton_identity():
    q = quat.from_yaw(0.8)
    assert abs(quat.yaw_of(q) - 0.8) < 1e-12
    # body x axis in the inertial frame points at yaw 0.8 (counter-clockwise from above, z up)
    x_world = quat.rotate_inv(q, (1.0, 0.0, 0.0))
    np.testing.assert_allclose(x_world, (math.cos(0.8), math.sin(0.8), 0.0), atol=1e-12)
    assert quat.to_hamilton(q) == q and quat.from_hamilton(q) == q


def test_normalize_rejects_zero_and_nan():
    for bad in ((0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0)):
        try:
            quat.normalize(bad)
        except ValueError:
            continue
        raise AssertionError(f"normalize accepted {bad}")
