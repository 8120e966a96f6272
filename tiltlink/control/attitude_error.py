"""Attitude tracking errors, Sec. IV-A: eqs. (13), (14), (18), (20), with (19) holding exactly.

The singularity of the split (q0² + q3² = 0: the desired thrust axis exactly opposite the current one) is
resolved deterministically: the yaw error is taken as the identity and the reduced error as the whole error,
``q_red = (0, q1, q2, 0)``, ``q_yaw = (1, 0, 0, 0)``. That is one of the 180° shortest rotations (17) admits, it
is finite, and (19) still holds. Using ``hypot`` and dividing q0 and q3 (not the products) by it keeps tiny but non-zero
q0² + q3² free of underflow and overflow, so the special case applies only to an exact zero.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from tiltlink.control.quat import Quat, Vec3, mul


class ErrorSplit(NamedTuple):
    """The reduced-attitude and yaw errors of one attitude error ``q_e`` (paper product: q_e = q_yaw ⊗ q_red)."""

    q_red: Quat
    q_yaw: Quat


def attitude_error(q: Quat, q_d: Quat) -> Quat:
    """Eq. (13): ``q_e = q_d ⊗ q⁻¹`` (paper product), i.e. ``q⁻¹ ⊗_H q_d``; its vector part is in body axes."""
    return mul(q_d, (q[0], -q[1], -q[2], -q[3]))  # (13), with q⁻¹ of a unit quaternion


def desired_rate_in_body(q_e: Quat, w_d: Vec3) -> Vec3:
    """``ω̄_d = R(q_e)⁻¹ ω_d`` of eq. (14): the desired rate (given in B_d) expressed in the body frame B."""
    q0, q1, q2, q3 = q_e
    x, y, z = w_d
    # R(q_e)^T w_d = w_d + 2 q~ x (q~ x w_d) + 2 q0 (q~ x w_d)
    cx = q2 * z - q3 * y
    cy = q3 * x - q1 * z
    cz = q1 * y - q2 * x
    return (
        x + 2.0 * q0 * cx + 2.0 * (q2 * cz - q3 * cy),
        y + 2.0 * q0 * cy + 2.0 * (q3 * cx - q1 * cz),
        z + 2.0 * q0 * cz + 2.0 * (q1 * cy - q2 * cx),
    )


def rate_error(q_e: Quat, w: Vec3, w_d: Vec3) -> Vec3:
    """Eq. (14): ``ω_e = ω̄_d - ω`` [rad/s], body frame."""
    bx, by, bz = desired_rate_in_body(q_e, w_d)
    return (bx - w[0], by - w[1], bz - w[2])


_TINY = 2.0**-500  # [-] below this, hypot(q0, q3) is rescaled before dividing by it
_SCALE = 2.0**600


def split(q_e: Quat) -> ErrorSplit:
    """Eqs. (18) and (20): ``q_e = q_yaw ⊗ q_red`` (19), with ``q_red`` tilting about a body-xy axis only."""
    q0, q1, q2, q3 = q_e
    s = math.hypot(q0, q3)  # sqrt(q0² + q3²)
    if s < _TINY:
        if s == 0.0:  # thrust axis exactly reversed: see the module docstring
            return ErrorSplit((0.0, q1, q2, 0.0), (1.0, 0.0, 0.0, 0.0))
        # within ~1e-150 of the singularity: a subnormal s has too few significant bits for q0/s, q3/s to be
        # unit, so scale q0, q3 by an exact power of two first (c0, c3 do not depend on the scale)
        a0, a3 = q0 * _SCALE, q3 * _SCALE
        h = math.hypot(a0, a3)
        c0, c3 = a0 / h, a3 / h
    else:
        c0, c3 = q0 / s, q3 / s  # both within [-1, 1]
    return ErrorSplit(
        (s, c0 * q1 - q2 * c3, c0 * q2 + q1 * c3, 0.0),  # (18)
        (c0, 0.0, 0.0, c3),  # (20)
    )


def reduced_angle(q_e: Quat) -> float:
    """Angle of the reduced-attitude error φ_red [rad] in [0, π]: the angle between current and desired z axes."""
    return 2.0 * math.atan2(math.hypot(q_e[1], q_e[2]), math.hypot(q_e[0], q_e[3]))


def yaw_angle(q_e: Quat) -> float:
    """Angle of the yaw error φ_yaw [rad] in [0, π] (sign-invariant: ``q_e`` and ``-q_e`` give the same)."""
    return 2.0 * math.atan2(abs(q_e[3]), abs(q_e[0]))
