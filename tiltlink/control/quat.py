"""Unit quaternions in the paper's convention, Sec. II, eqs. (1)-(5) and (11).

A quaternion is a plain tuple ``(q0, q1, q2, q3)`` of floats: scalar first, then the vector part.

Convention (checked numerically against the paper's own definitions; ``docs/architecture.md#frames-and-conventions``):

* ``q`` is the attitude of the body frame B relative to the inertial frame I, eq. (1). Numerically it is the
  standard Hamilton body-to-world quaternion, so the coordinates convert unchanged (:func:`to_hamilton`,
  :func:`from_hamilton` are the identity) — only the product order differs: the paper's product (3) is the
  reversed Hamilton product, ``mul(q, p) == hamilton_mul(p, q)``.
* ``rotmat(q)`` of eq. (5) maps inertial coordinates to body coordinates (it is the transpose of the usual active
  Hamilton matrix), and ``rotmat(mul(q, p)) == rotmat(q) @ rotmat(p)``.

Everything here is pure and allocation-light: tuples in, tuples out, ``math`` only.
"""

from __future__ import annotations

import math

Quat = tuple[float, float, float, float]
Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


def mul(q: Quat, p: Quat) -> Quat:
    """Paper product ``q ⊗ p``, eq. (3): the rotation p followed by q (``q_F2 = q ⊗ q_F1``, eq. (2))."""
    q0, q1, q2, q3 = q
    p0, p1, p2, p3 = p
    # (3): [q0, -q~^T; q~, q0 I - [q~]x] p
    return (
        q0 * p0 - q1 * p1 - q2 * p2 - q3 * p3,
        q1 * p0 + q0 * p1 + q3 * p2 - q2 * p3,
        q2 * p0 - q3 * p1 + q0 * p2 + q1 * p3,
        q3 * p0 + q2 * p1 - q1 * p2 + q0 * p3,
    )


def hamilton_mul(a: Quat, b: Quat) -> Quat:
    """The standard Hamilton product ``a ⊗_H b`` (equal to the paper's ``mul(b, a)``)."""
    return mul(b, a)


def inv(q: Quat) -> Quat:
    """Inverse of a unit quaternion, ``q⁻¹ = (q0, -q~)`` (Sec. II)."""
    return (q[0], -q[1], -q[2], -q[3])


def norm(q: Quat) -> float:
    return math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


def normalize(q: Quat) -> Quat:
    """``q / |q|``. Raises ``ValueError`` for a zero or non-finite quaternion (no silent identity)."""
    n = norm(q)
    if not (n > 0.0 and math.isfinite(n)):
        raise ValueError(f"cannot normalize quaternion {q!r}")
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def rotmat(q: Quat) -> Mat3:
    """R(q) of eq. (5): ``(q0² - q~ᵀq~) I + 2 (q~ q~ᵀ - q0 [q~]x)``; maps inertial to body coordinates."""
    q0, q1, q2, q3 = q
    d = q0 * q0 - q1 * q1 - q2 * q2 - q3 * q3
    return (
        (d + 2.0 * q1 * q1, 2.0 * (q1 * q2 + q0 * q3), 2.0 * (q1 * q3 - q0 * q2)),
        (2.0 * (q1 * q2 - q0 * q3), d + 2.0 * q2 * q2, 2.0 * (q2 * q3 + q0 * q1)),
        (2.0 * (q1 * q3 + q0 * q2), 2.0 * (q2 * q3 - q0 * q1), d + 2.0 * q3 * q3),
    )


def rotate(q: Quat, v: Vec3) -> Vec3:
    """``R(q) v``: a vector's inertial coordinates to body coordinates (eq. (5))."""
    q0, q1, q2, q3 = q
    x, y, z = v
    # R(q) v = v + 2 q~ x (q~ x v) - 2 q0 (q~ x v)   (expanded eq. (5) for a unit q)
    cx = q2 * z - q3 * y
    cy = q3 * x - q1 * z
    cz = q1 * y - q2 * x
    return (
        x - 2.0 * q0 * cx + 2.0 * (q2 * cz - q3 * cy),
        y - 2.0 * q0 * cy + 2.0 * (q3 * cx - q1 * cz),
        z - 2.0 * q0 * cz + 2.0 * (q1 * cy - q2 * cx),
    )


def rotate_inv(q: Quat, v: Vec3) -> Vec3:
    """``R(q)⁻¹ v = R(q)ᵀ v``: a vector's body coordinates to inertial coordinates."""
    return rotate((q[0], -q[1], -q[2], -q[3]), v)


def derivative(q: Quat, w: Vec3) -> Quat:
    """Attitude kinematics, eq. (11): ``q̇ = ½ [-q~ᵀ; q0 I + [q~]x] ω`` with ω in the body frame [rad/s]."""
    q0, q1, q2, q3 = q
    wx, wy, wz = w
    return (
        0.5 * (-q1 * wx - q2 * wy - q3 * wz),
        0.5 * (q0 * wx - q3 * wy + q2 * wz),
        0.5 * (q3 * wx + q0 * wy - q1 * wz),
        0.5 * (-q2 * wx + q1 * wy + q0 * wz),
    )


def from_axis_angle(axis: Vec3, angle: float) -> Quat:
    """Eq. (1): rotation by ``angle`` [rad] about the unit vector ``axis``. A zero axis gives the identity."""
    n = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
    if n == 0.0:
        return IDENTITY
    s = math.sin(0.5 * angle) / n
    return (math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s)


def to_axis_angle(q: Quat) -> tuple[Vec3, float]:
    """Inverse of eq. (1): ``(n, φ)`` with φ in [0, 2π); the identity gives ``((1, 0, 0), 0)``."""
    s = math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if s == 0.0:
        return (1.0, 0.0, 0.0), 0.0
    return (q[1] / s, q[2] / s, q[3] / s), 2.0 * math.atan2(s, q[0])


def angle(q: Quat) -> float:
    """The rotation angle of ``q`` in [0, π] [rad], the same for ``q`` and ``-q`` (shortest rotation)."""
    s = math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return 2.0 * math.atan2(s, abs(q[0]))


def from_yaw(yaw: float) -> Quat:
    """Rotation by ``yaw`` [rad] about the inertial z axis (z up, counter-clockwise seen from above)."""
    return (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


def yaw_of(q: Quat) -> float:
    """Heading [rad] of the body x axis projected on the horizontal plane (z-y-x Euler yaw)."""
    q0, q1, q2, q3 = q
    return math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))


def to_hamilton(q: Quat) -> Quat:
    """The standard Hamilton body-to-world quaternion (w, x, y, z): the same four numbers (module docstring)."""
    return (q[0], q[1], q[2], q[3])


def from_hamilton(q: Quat) -> Quat:
    """The paper's attitude quaternion from a Hamilton body-to-world (w, x, y, z): the same four numbers."""
    return (q[0], q[1], q[2], q[3])
