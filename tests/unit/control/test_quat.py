"""Quaternion conventions of Sec. II, checked against independent references: a textbook Hamilton product and
eq. (5) written out here, and scipy's rotations (scalar-last, Hamilton, body -> world: paper-notes says the
paper's attitude quaternion is numerically the standard Hamilton body-to-world one; only the product order of
(3) is reversed, and R(q) of (5) maps inertial to body coordinates)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tiltlink.control import quat


def _normalized(q):
    n = math.sqrt(sum(x * x for x in q))
    return tuple(x / n for x in q)


finite = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.tuples(finite, finite, finite, finite).filter(lambda q: sum(x * x for x in q) > 1e-3).map(_normalized)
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


def printed_rotmat(q):
    """Eq. (5) as printed: (q0² − q̃ᵀq̃) I + 2 q̃ q̃ᵀ − 2 q0 [q̃]×."""
    q0, v = q[0], np.array(q[1:])
    skew = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return (q0 * q0 - v @ v) * np.eye(3) + 2.0 * np.outer(v, v) - 2.0 * q0 * skew


def _rot(q):
    """scipy Rotation of a scalar-first Hamilton body -> world quaternion."""
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def _wxyz(r):
    x, y, z, w = r.as_quat()
    return (w, x, y, z)


def _same_rotation(a, b, atol=1e-9):
    return np.allclose(a, b, atol=atol) or np.allclose(a, [-x for x in b], atol=atol)


# --- product, eq. (3) -------------------------------------------------------------------------------------
@given(quats, quats)
def test_product_is_reversed_hamilton(q, p):
    np.testing.assert_allclose(quat.mul(q, p), ham(p, q), atol=1e-12)
    np.testing.assert_allclose(quat.hamilton_mul(q, p), ham(q, p), atol=1e-12)


@given(quats, quats)
def test_product_is_scipy_composition_in_reverse_order(q, p):
    """q ⊗ p = p ⊗_H q, which scipy writes ``R_p * R_q``; the product of unit quaternions stays unit."""
    got = _rot(quat.mul(q, p))
    np.testing.assert_allclose(got.as_matrix(), (_rot(p) * _rot(q)).as_matrix(), atol=1e-12)
    assert abs(quat.norm(quat.mul(q, p)) - 1.0) < 1e-12


@given(quats, quats, quats)
def test_product_is_associative_and_not_commutative_in_general(q, p, r):
    np.testing.assert_allclose(quat.mul(quat.mul(q, p), r), quat.mul(q, quat.mul(p, r)), atol=1e-12)
    # q ⊗ p − p ⊗ q = 2 (0, ±q̃ × p̃): the commutator is the cross product of the vector parts, with the sign
    # of the reversed product: paper (3) has −[q̃]× where Hamilton has +
    d = np.subtract(quat.mul(q, p), quat.mul(p, q))
    np.testing.assert_allclose(d, [0.0, *(-2.0 * np.cross(q[1:], p[1:]))], atol=1e-12)


# --- rotation matrix, eq. (5) -----------------------------------------------------------------------------
@given(quats, vecs)
def test_rotmat_is_printed_eq_5_and_the_transpose_of_scipys_body_to_world(q, v):
    r = np.array(quat.rotmat(q))
    np.testing.assert_allclose(r, printed_rotmat(q), atol=1e-12)
    np.testing.assert_allclose(r, _rot(q).as_matrix().T, atol=1e-12)
    np.testing.assert_allclose(quat.rotate(q, v), _rot(q).inv().apply(v), atol=1e-10)  # inertial -> body
    np.testing.assert_allclose(quat.rotate_inv(q, v), _rot(q).apply(v), atol=1e-10)  # body -> inertial


@given(quats, quats)
def test_rotation_matrix_is_a_homomorphism(q, p):
    lhs = np.array(quat.rotmat(quat.mul(q, p)))
    np.testing.assert_allclose(lhs, printed_rotmat(q) @ printed_rotmat(p), atol=1e-12)


@given(quats, vecs)
def test_inverse_is_the_inverse_rotation(q, v):
    qi = quat.inv(q)
    np.testing.assert_allclose(_rot(qi).as_matrix(), _rot(q).inv().as_matrix(), atol=1e-12)
    np.testing.assert_allclose(np.array(quat.rotmat(qi)), printed_rotmat(q).T, atol=1e-12)
    np.testing.assert_allclose(quat.rotate_inv(q, v), printed_rotmat(q).T @ np.array(v), atol=1e-10)


def test_a_known_rotation_by_hand():
    """90 deg about z (counter-clockwise seen from above, z up): the body x axis points along inertial +y,
    so the inertial x axis has body coordinates (0, −1, 0)."""
    q = quat.from_axis_angle((0.0, 0.0, 1.0), math.pi / 2)
    np.testing.assert_allclose(q, (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)), atol=1e-15)
    np.testing.assert_allclose(quat.rotate_inv(q, (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(quat.rotate(q, (1.0, 0.0, 0.0)), (0.0, -1.0, 0.0), atol=1e-15)
    # (2): q_F2 = q ⊗ q_F1 is "q_F1 first, then q about the rotated axes": 90 deg about z then 90 deg about the
    # new body x (which points along inertial y) turns body z to inertial +x
    x90 = quat.from_axis_angle((1.0, 0.0, 0.0), math.pi / 2)
    both = quat.mul(x90, q)
    np.testing.assert_allclose(quat.rotate_inv(both, (0.0, 0.0, 1.0)), (1.0, 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(quat.rotate_inv(both, (1.0, 0.0, 0.0)), (0.0, 1.0, 0.0), atol=1e-15)


# --- kinematics, eq. (11) ---------------------------------------------------------------------------------
@given(quats, vecs)
@settings(max_examples=50)
def test_kinematics_is_half_q_times_omega_hamilton(q, w):
    """(11) equals q̇ = ½ q ⊗_H (0, ω) and integrates to q ⊗_H exp(ω dt / 2)."""
    expected = tuple(0.5 * c for c in ham(q, (0.0, *w)))
    np.testing.assert_allclose(quat.derivative(q, w), expected, atol=1e-12)


def test_kinematics_integrates_to_the_body_rotation():
    q = _normalized((0.9, 0.1, -0.3, 0.2))
    w = (0.4, -1.1, 2.0)
    dt = 1e-4
    x = q
    for _ in range(10000):  # 1 s, RK4
        k1 = quat.derivative(x, w)
        k2 = quat.derivative(tuple(a + 0.5 * dt * b for a, b in zip(x, k1)), w)
        k3 = quat.derivative(tuple(a + 0.5 * dt * b for a, b in zip(x, k2)), w)
        k4 = quat.derivative(tuple(a + dt * b for a, b in zip(x, k3)), w)
        x = tuple(a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4))
    # scipy: a constant body rate ω for 1 s is the body-fixed rotation exp(ω) applied after q
    want = (_rot(q) * Rotation.from_rotvec(w)).as_matrix()
    np.testing.assert_allclose(_rot(x).as_matrix(), want, atol=1e-9)
    assert abs(sum(c * c for c in x) - 1.0) < 1e-9


# --- axis-angle, yaw, Hamilton conversion -----------------------------------------------------------------
@given(st.floats(-3.0, 3.0), vecs.filter(lambda v: sum(c * c for c in v) > 1e-6))
def test_axis_angle_against_scipy_rotvec(angle, axis):
    n = np.array(axis) / np.linalg.norm(axis)
    q = quat.from_axis_angle(axis, angle)
    assert abs(quat.norm(q) - 1.0) < 1e-12
    np.testing.assert_allclose(_rot(q).as_matrix(), Rotation.from_rotvec(n * angle).as_matrix(), atol=1e-12)
    a, phi = quat.to_axis_angle(q)
    assert 0.0 <= phi < 2.0 * math.pi
    np.testing.assert_allclose(Rotation.from_rotvec(np.array(a) * phi).as_matrix(), _rot(q).as_matrix(), atol=1e-9)
    assert quat.angle(q) == pytest.approx(_rot(q).magnitude(), abs=1e-9)
    assert quat.angle(tuple(-c for c in q)) == pytest.approx(abs(angle), abs=1e-9)  # -q: the same rotation


@given(st.floats(-math.pi + 1e-6, math.pi - 1e-6), st.floats(-1.4, 1.4), st.floats(-3.0, 3.0))
def test_yaw_helpers_against_scipy_euler(yaw, pitch, roll):
    assert _same_rotation(quat.from_yaw(yaw), _wxyz(Rotation.from_euler("z", yaw)), atol=1e-12)
    q = _wxyz(Rotation.from_euler("ZYX", [yaw, pitch, roll]))  # z-y-x Euler: yaw first about inertial z
    assert quat.yaw_of(q) == pytest.approx(yaw, abs=1e-9)
    # the heading is the body x axis projected on the horizontal plane
    x_world = quat.rotate_inv(q, (1.0, 0.0, 0.0))
    assert math.atan2(x_world[1], x_world[0]) == pytest.approx(yaw, abs=1e-9)


@given(quats, vecs)
def test_to_and_from_hamilton_give_scipys_body_to_world_attitude(q, v):
    """The Hamilton quaternion handed to a standard library (scipy, PX4) rotates body vectors to the world as
    R(q)ᵀ does (eq. (5)); and a standard quaternion read back gives the paper's attitude of the same rotation."""
    h = quat.to_hamilton(q)
    np.testing.assert_allclose(_rot(h).apply(v), printed_rotmat(q).T @ np.array(v), atol=1e-10)
    r = _rot(q)
    back = quat.from_hamilton(_wxyz(r))
    np.testing.assert_allclose(printed_rotmat(back), r.as_matrix().T, atol=1e-12)


@pytest.mark.parametrize(
    "bad", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (math.inf, 0.0, 0.0, 0.0), (1e-320, 0.0, 0.0, 0.0)]
)
def test_normalize_rejects_zero_and_non_finite(bad):
    """No silent identity: zero, NaN, inf, and a quaternion whose squared norm underflows to 0 are refused."""
    with pytest.raises(ValueError, match="cannot normalize"):
        quat.normalize(bad)


@given(quats, st.floats(1e-3, 1e3))
def test_normalize_scales_to_unit_length(q, s):
    np.testing.assert_allclose(quat.normalize(tuple(s * c for c in q)), q, atol=1e-12)
