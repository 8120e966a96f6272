"""NumPy batch forms of the core's equations, for N vehicles at once (the convergence sweep).

Every function takes arrays with a leading batch axis — quaternions ``(N, 4)`` as (q0, q1, q2, q3), vectors
``(N, 3)`` — and returns arrays of the same kind. Each one is the batch twin of a scalar function of the core
(tested equal on random inputs in ``tests/unit/control/test_batch_equals_scalar.py``):

* :func:`attitude_error` — eq. (13), :func:`tiltlink.control.attitude_error.attitude_error`;
* :func:`split` — eqs. (18) and (20), :func:`tiltlink.control.attitude_error.split` (same singularity rule);
* :func:`tilt_prioritized` — eq. (21) with (22), (23), :func:`tiltlink.control.laws.tilt_prioritized` (and ``exact``);
* :func:`conventional` — eq. (35), :func:`tiltlink.control.laws.conventional`;
* :func:`allocate_plus` — eqs. (41)-(47), :class:`tiltlink.control.allocation.PlusPrioritized`;
* :func:`rk4_attitude` — one RK4 step of the attitude dynamics (11)-(12) with the torque held
  (:func:`rk4_attitude_staged`: the torque given per RK4 stage).

The compiled twin of the sweep's whole closed loop (law, allocation, RK4, 1° tests) is
:mod:`tiltlink.control.kernel`; it reproduces these functions bit for bit.

The laws here take the set-point case the sweep needs: constant ``q_d`` with ω_d = ω̇_d = 0 is allowed, and so
is any ω_d, ω̇_d given per vehicle.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tiltlink.control.laws import AttitudeGains

Array = NDArray[np.float64]

__all__ = [
    "allocate_plus",
    "attitude_error",
    "conventional",
    "cross",
    "desired_rate_in_body",
    "quat_mul",
    "reduced_angle",
    "rk4_attitude",
    "rk4_attitude_staged",
    "split",
    "tilt_prioritized",
    "yaw_angle",
]


def cross(a: Array, b: Array) -> Array:
    """``a × b`` row by row for ``(N, 3)`` arrays (either may be one ``(3,)`` row), written out: the same
    products and differences as ``np.cross``, so the same bits, without its axis handling (a 2-row call: 9.7
    against 23 µs). The reorientation experiment steps one vehicle at a time and calls it 120 000 times: its
    quick form took 3.45 s instead of 8.5 s."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def quat_mul(q: Array, p: Array) -> Array:
    """Paper product ``q ⊗ p``, eq. (3), row by row."""
    q0, q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    p0, p1, p2, p3 = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    return np.stack(
        (
            q0 * p0 - q1 * p1 - q2 * p2 - q3 * p3,
            q1 * p0 + q0 * p1 + q3 * p2 - q2 * p3,
            q2 * p0 - q3 * p1 + q0 * p2 + q1 * p3,
            q3 * p0 + q2 * p1 - q1 * p2 + q0 * p3,
        ),
        axis=1,
    )


def attitude_error(q: Array, q_d: Array) -> Array:
    """Eq. (13): ``q_e = q_d ⊗ q⁻¹`` (paper product); its vector part is in body axes."""
    q_inv = q * np.array([1.0, -1.0, -1.0, -1.0])
    return quat_mul(q_d, q_inv)


def desired_rate_in_body(q_e: Array, w_d: Array) -> Array:
    """``ω̄_d = R(q_e)⁻¹ ω_d`` of eq. (14) [rad/s]."""
    q0 = q_e[:, 0:1]
    v = q_e[:, 1:4]
    c = cross(v, w_d)
    return w_d + 2.0 * q0 * c + 2.0 * cross(v, c)


def split(q_e: Array) -> tuple[Array, Array]:
    """Eqs. (18) and (20): ``(q_red, q_yaw)`` with q_e = q_yaw ⊗ q_red (19).

    Where q0² + q3² = 0 exactly, q_red = (0, q1, q2, 0) and q_yaw = identity, as in the scalar core.
    """
    q0, q1, q2, q3 = q_e[:, 0], q_e[:, 1], q_e[:, 2], q_e[:, 3]
    s = np.hypot(q0, q3)
    sing = s == 0.0
    tiny = s < 2.0**-500  # as the scalar core: rescale by an exact power of two before dividing
    scale = np.where(tiny, 2.0**600, 1.0)
    a0, a3 = q0 * scale, q3 * scale
    d = np.where(sing, 1.0, np.hypot(a0, a3))
    c0, c3 = a0 / d, a3 / d
    red = np.stack((s, c0 * q1 - q2 * c3, c0 * q2 + q1 * c3, np.zeros_like(s)), axis=1)  # (18)
    yaw = np.stack((c0, np.zeros_like(s), np.zeros_like(s), c3), axis=1)  # (20)
    if sing.any():
        red[sing] = np.stack((np.zeros(sing.sum()), q1[sing], q2[sing], np.zeros(sing.sum())), axis=1)
        yaw[sing] = (1.0, 0.0, 0.0, 0.0)
    return red, yaw


def reduced_angle(q_e: Array) -> Array:
    """φ_red [rad] in [0, π]: the angle between the current and desired thrust axes."""
    return 2.0 * np.arctan2(np.hypot(q_e[:, 1], q_e[:, 2]), np.hypot(q_e[:, 0], q_e[:, 3]))


def yaw_angle(q_e: Array) -> Array:
    """φ_yaw [rad] in [0, π], sign-invariant."""
    return 2.0 * np.arctan2(np.abs(q_e[:, 3]), np.abs(q_e[:, 0]))


def _feedforward(q_e: Array, w: Array, w_bar: Array, w_e: Array, dw_d: Array, inertia: Array, exact: bool) -> Array:
    """τ_ff of eq. (23): ``J ω̇_d - Jω × ω`` (erratum 3's ``J dω̄_d/dt`` when ``exact``)."""
    acc = desired_rate_in_body(q_e, dw_d) + cross(w_e, w_bar) if exact else dw_d
    return inertia * acc - cross(inertia * w, w)


def _rates(q: Array, w: Array, q_d: Array, w_d: Array | None) -> tuple[Array, Array, Array]:
    q_e = attitude_error(q, q_d)  # (13)
    w_bar = desired_rate_in_body(q_e, w_d) if w_d is not None else np.zeros_like(w)
    return q_e, w_bar, w_bar - w  # (14)


def tilt_prioritized(
    q: Array,
    w: Array,
    q_d: Array,
    gains: AttitudeGains,
    inertia: tuple[float, float, float],
    w_d: Array | None = None,
    dw_d: Array | None = None,
    exact: bool = False,
) -> Array:
    """Eq. (21): ``τ = k_p,xy q~_red + k_p,z sgn(q0) q~_yaw + K_d ω_e + τ_ff`` [N m], shape (N, 3)."""
    J = np.asarray(inertia, dtype=float)
    q_e, w_bar, w_e = _rates(q, w, q_d, w_d)
    red, yaw = split(q_e)  # (18), (20)
    sgn = np.where(q_e[:, 0] >= 0.0, 1.0, -1.0)  # (22)
    p = np.stack((gains.kp_xy * red[:, 1], gains.kp_xy * red[:, 2], gains.kp_z * sgn * yaw[:, 3]), axis=1)
    kd = np.array([gains.kd_xy, gains.kd_xy, gains.kd_z])
    ff = _feedforward(q_e, w, w_bar, w_e, dw_d if dw_d is not None else np.zeros_like(w), J, exact)
    tau = p + kd * w_e + ff  # (21)
    if exact:  # paper-notes erratum 5: τ_xy -= J_xx ω_e,z (e_z × ω_e,xy)
        tau[:, 0] += J[0] * w_e[:, 2] * w_e[:, 1]
        tau[:, 1] -= J[0] * w_e[:, 2] * w_e[:, 0]
    return tau


def conventional(
    q: Array,
    w: Array,
    q_d: Array,
    gains: AttitudeGains,
    inertia: tuple[float, float, float],
    w_d: Array | None = None,
    dw_d: Array | None = None,
    exact: bool = False,
) -> Array:
    """Eq. (35): ``τ = sgn(q0) K_p q~_e + K_d ω_e + τ_ff`` [N m], shape (N, 3)."""
    J = np.asarray(inertia, dtype=float)
    q_e, w_bar, w_e = _rates(q, w, q_d, w_d)
    sgn = np.where(q_e[:, 0] >= 0.0, 1.0, -1.0)[:, None]  # (22)
    kp = np.array([gains.kp_xy, gains.kp_xy, gains.kp_z])
    kd = np.array([gains.kd_xy, gains.kd_xy, gains.kd_z])
    ff = _feedforward(q_e, w, w_bar, w_e, dw_d if dw_d is not None else np.zeros_like(w), J, exact)
    return sgn * kp * q_e[:, 1:4] + kd * w_e + ff  # (35)


def allocate_plus(
    f: Array, tau: Array, arm_length: float, kappa: float, u_min: float, u_max: float
) -> tuple[Array, Array, Array]:
    """Eqs. (41)-(47) for the plus layout (9): ``(f̂ (N,), τ̂ (N, 3), flags (N, 3))``.

    ``flags`` columns: roll/pitch torque constrained (42)-(43), thrust constrained (45), yaw constrained (47).
    """
    l, k = arm_length, kappa
    tmax = (u_max - u_min) * l  # (41)
    htx = np.clip(tau[:, 0], -tmax, tmax)  # (42)
    hty = np.clip(tau[:, 1], -tmax, tmax)  # (43)
    ax = np.abs(htx) / l
    ay = np.abs(hty) / l
    hf = np.clip(f, 4.0 * u_min + ax + ay, 4.0 * u_max - ax - ay)  # (44)-(45)
    z_min = k * np.maximum(4.0 * u_min - hf + 2.0 * ay, -4.0 * u_max + hf + 2.0 * ax)  # (46)
    z_max = k * np.minimum(4.0 * u_max - hf - 2.0 * ay, -4.0 * u_min + hf - 2.0 * ax)
    htz = np.minimum(np.maximum(tau[:, 2], z_min), z_max)  # (47)
    flags = np.stack(((htx != tau[:, 0]) | (hty != tau[:, 1]), hf != f, htz != tau[:, 2]), axis=1)
    return hf, np.stack((htx, hty, htz), axis=1), flags


def _deriv(q: Array, w: Array, tau: Array, J: Array) -> tuple[Array, Array]:
    """(11) and (12): q̇ = ½ [-q~ᵀ; q0 I + [q~]x] ω, J ω̇ = Jω × ω + τ."""
    q0 = q[:, 0:1]
    v = q[:, 1:4]
    dq0 = -0.5 * np.sum(v * w, axis=1, keepdims=True)
    dv = 0.5 * (q0 * w + cross(v, w))
    dw = (cross(J * w, w) + tau) / J
    return np.concatenate((dq0, dv), axis=1), dw


def rk4_attitude(
    q: Array, w: Array, tau: Array, inertia: tuple[float, float, float] | Array, dt: float
) -> tuple[Array, Array]:
    """One classic RK4 step of (11)-(12) over ``dt`` [s] with the body torque ``tau`` [N m] held; q renormalized.

    ``inertia`` is (3,) or one row per vehicle (N, 3) [kg m²].
    """
    return rk4_attitude_staged(q, w, tau, tau, tau, inertia, dt)


def rk4_attitude_staged(
    q: Array,
    w: Array,
    tau_1: Array,
    tau_23: Array,
    tau_4: Array,
    inertia: tuple[float, float, float] | Array,
    dt: float,
) -> tuple[Array, Array]:
    """:func:`rk4_attitude` with the torque given per stage: ``tau_1`` at the start, ``tau_23`` at the half step
    (stages 2 and 3), ``tau_4`` at the end (a torque moving along a known solution, e.g. a rotor lag)."""
    J = np.asarray(inertia, dtype=float)
    h = 0.5 * dt
    a_q, a_w = _deriv(q, w, tau_1, J)
    b_q, b_w = _deriv(q + h * a_q, w + h * a_w, tau_23, J)
    c_q, c_w = _deriv(q + h * b_q, w + h * b_w, tau_23, J)
    d_q, d_w = _deriv(q + dt * c_q, w + dt * c_w, tau_4, J)
    q1 = q + dt / 6.0 * (a_q + 2.0 * (b_q + c_q) + d_q)
    w1 = w + dt / 6.0 * (a_w + 2.0 * (b_w + c_w) + d_w)
    return q1 / np.linalg.norm(q1, axis=1, keepdims=True), w1
