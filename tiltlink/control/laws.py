"""Attitude control laws: the tilt-prioritized law (21)-(23) and the conventional quaternion PD law (35).

Both take ``(q, ω, q_d, ω_d, ω̇_d)`` — attitude, body rate [rad/s], desired attitude, desired rate and
angular acceleration given in the desired frame B_d [rad/s, rad/s²] — and return the body torque [N m].
Gains follow (37)-(38) or are given explicitly; Table I's values load as printed.

``exact=True`` (default off: the printed law) adds two corrections to the printed law (errata 3 and 5 in
``docs/architecture.md#errata-and-choices``):

* erratum 3: the feed-forward uses ``J dω̄_d/dt = J (ω_e × ω̄_d + R(q_e)⁻¹ ω̇_d)`` (the derivative in B the
  proof needs) instead of the printed ``J ω̇_d``; both coincide for set points;
* erratum 5: ``τ_xy -= J_xx ω_e,z (e_z × ω_e,xy)``, which leaves V̇1 (26) unchanged and cancels the rotation of
  the body-frame vector q̃_red by a yaw-rate error, so the reduced-attitude dynamics become exactly independent
  of the yaw torque (the printed law decouples V1 and V̇1, not the trajectory).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from tiltlink.control.attitude_error import attitude_error, desired_rate_in_body
from tiltlink.control.quat import Quat, Vec3


@dataclass(frozen=True, slots=True)
class AttitudeGains:
    """Gains of (21)/(35): ``K_p = diag(kp_xy, kp_xy, kp_z)`` [N m], ``K_d = diag(kd_xy, kd_xy, kd_z)`` [N m s]."""

    kp_xy: float
    kd_xy: float
    kp_z: float
    kd_z: float

    def __post_init__(self) -> None:
        for name in ("kp_xy", "kd_xy", "kp_z", "kd_z"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"attitude gain {name} must be a positive number, got {value!r}")

    @classmethod
    def from_time_constants(
        cls, inertia: Vec3, sigma_xy: float, zeta_xy: float, sigma_z: float, zeta_z: float
    ) -> AttitudeGains:
        """Eqs. (37)-(38): gains that make the linearized error dynamics (36) a second-order system with time
        constants σ [s] and damping ratios ζ [-] about the roll/pitch and the yaw axes."""
        jxx, _, jzz = inertia
        return cls(
            kp_xy=2.0 * jxx / sigma_xy**2,  # (37)
            kd_xy=2.0 * jxx * zeta_xy / sigma_xy,  # (38)
            kp_z=2.0 * jzz / sigma_z**2,  # (37)
            kd_z=2.0 * jzz * zeta_z / sigma_z,  # (38)
        )

    def time_constants(self, inertia: Vec3) -> tuple[float, float, float, float]:
        """Inverse of (37)-(38): ``(σ_xy, ζ_xy, σ_z, ζ_z)``."""
        jxx, _, jzz = inertia
        s_xy = math.sqrt(2.0 * jxx / self.kp_xy)
        s_z = math.sqrt(2.0 * jzz / self.kp_z)
        return s_xy, self.kd_xy * s_xy / (2.0 * jxx), s_z, self.kd_z * s_z / (2.0 * jzz)


class LawResult(NamedTuple):
    """A law's torque and the intermediate quantities the bridge logs and reuses."""

    tau: Vec3  # [N m] body torque
    q_e: Quat  # attitude error (13)
    p_term: Vec3  # [N m] proportional part of the torque (first two terms of (21), or of (35))
    w_e: Vec3  # [rad/s] rate error (14)


def _feedforward(
    q_e: Quat, w: Vec3, w_bar: Vec3, w_e: Vec3, dw_d: Vec3, inertia: Vec3, exact: bool
) -> tuple[float, float, float]:
    """τ_ff of eq. (23): ``J ω̇_d - Jω × ω`` (with erratum 3's ``J dω̄_d/dt`` when ``exact``)."""
    jx, jy, jz = inertia
    wx, wy, wz = w
    if exact:
        ax, ay, az = desired_rate_in_body(q_e, dw_d)  # R(q_e)^-1 ω̇_d
        ex, ey, ez = w_e
        bx, by, bz = w_bar
        ax += ey * bz - ez * by  # + ω_e × ω̄_d
        ay += ez * bx - ex * bz
        az += ex * by - ey * bx
    else:
        ax, ay, az = dw_d
    hx, hy, hz = jx * wx, jy * wy, jz * wz  # Jω
    return (
        jx * ax - (hy * wz - hz * wy),  # J ω̇_d - (Jω × ω)
        jy * ay - (hz * wx - hx * wz),
        jz * az - (hx * wy - hy * wx),
    )


def tilt_prioritized_terms(
    q: Quat,
    w: Vec3,
    q_d: Quat,
    w_d: Vec3,
    dw_d: Vec3,
    gains: AttitudeGains,
    inertia: Vec3,
    exact: bool = False,
) -> LawResult:
    """Eq. (21) with (18), (20), (22), (23); see :func:`tilt_prioritized`."""
    q_e = attitude_error(q, q_d)  # (13)
    q0, q1, q2, q3 = q_e
    w_bar = desired_rate_in_body(q_e, w_d)
    w_e = (w_bar[0] - w[0], w_bar[1] - w[1], w_bar[2] - w[2])  # (14)

    s = math.hypot(q0, q3)
    if s == 0.0:  # split singularity, resolved as in attitude_error.split: q_red = (0, q1, q2, 0), q_yaw = I
        rx, ry, yz = q1, q2, 0.0
    else:
        c0, c3 = q0 / s, q3 / s
        rx = c0 * q1 - q2 * c3  # q~_red, (18)
        ry = c0 * q2 + q1 * c3
        yz = c3 if q0 >= 0.0 else -c3  # sgn(q0) q~_yaw, (20) and (22)
    px = gains.kp_xy * rx
    py = gains.kp_xy * ry
    pz = gains.kp_z * yz

    fx, fy, fz = _feedforward(q_e, w, w_bar, w_e, dw_d, inertia, exact)
    ex, ey, ez = w_e
    tx = px + gains.kd_xy * ex + fx  # (21)
    ty = py + gains.kd_xy * ey + fy
    tz = pz + gains.kd_z * ez + fz
    if exact:  # erratum 5: τ_xy -= J_xx ω_e,z (e_z × ω_e,xy)
        jxx = inertia[0]
        tx += jxx * ez * ey
        ty -= jxx * ez * ex
    return LawResult((tx, ty, tz), q_e, (px, py, pz), w_e)


def tilt_prioritized(
    q: Quat,
    w: Vec3,
    q_d: Quat,
    w_d: Vec3,
    dw_d: Vec3,
    gains: AttitudeGains,
    inertia: Vec3,
    exact: bool = False,
) -> Vec3:
    """The tilt-prioritized law, eq. (21): ``τ = k_p,xy q~_red + k_p,z sgn(q0) q~_yaw + K_d ω_e + τ_ff`` [N m]."""
    return tilt_prioritized_terms(q, w, q_d, w_d, dw_d, gains, inertia, exact).tau


def conventional_terms(
    q: Quat,
    w: Vec3,
    q_d: Quat,
    w_d: Vec3,
    dw_d: Vec3,
    gains: AttitudeGains,
    inertia: Vec3,
    exact: bool = False,
) -> LawResult:
    """Eq. (35) with (23); see :func:`conventional`. ``exact`` only changes the feed-forward (erratum 3)."""
    q_e = attitude_error(q, q_d)  # (13)
    sign = 1.0 if q_e[0] >= 0.0 else -1.0  # (22)
    w_bar = desired_rate_in_body(q_e, w_d)
    w_e = (w_bar[0] - w[0], w_bar[1] - w[1], w_bar[2] - w[2])  # (14)
    px = sign * gains.kp_xy * q_e[1]
    py = sign * gains.kp_xy * q_e[2]
    pz = sign * gains.kp_z * q_e[3]
    fx, fy, fz = _feedforward(q_e, w, w_bar, w_e, dw_d, inertia, exact)
    return LawResult(
        (
            px + gains.kd_xy * w_e[0] + fx,  # (35)
            py + gains.kd_xy * w_e[1] + fy,
            pz + gains.kd_z * w_e[2] + fz,
        ),
        q_e,
        (px, py, pz),
        w_e,
    )


def conventional(
    q: Quat,
    w: Vec3,
    q_d: Quat,
    w_d: Vec3,
    dw_d: Vec3,
    gains: AttitudeGains,
    inertia: Vec3,
    exact: bool = False,
) -> Vec3:
    """The conventional quaternion PD law, eq. (35): ``τ = sgn(q0) K_p q~_e + K_d ω_e + τ_ff`` [N m]."""
    return conventional_terms(q, w, q_d, w_d, dw_d, gains, inertia, exact).tau


def rate_setpoint(result: LawResult, w: Vec3, gains: AttitudeGains) -> Vec3:
    """Body-rate set point [rad/s] that reproduces a law through a proportional rate loop of gain K_d.

    τ = P + K_d ω_e + τ_ff = K_d (ω_sp - ω) + τ_ff with ``ω_sp = ω̄_d + K_d⁻¹ P`` (per axis, P the
    proportional terms of (21) or (35)). An autopilot whose rate loop is ``τ = K_d (ω_sp - ω)`` (plus its own
    feed-forward) applies the same torque; the allocation then runs on the vehicle, not in tiltlink.
    """
    px, py, pz = result.p_term
    ex, ey, ez = result.w_e
    return (
        w[0] + ex + px / gains.kd_xy,  # ω̄_d = ω + ω_e
        w[1] + ey + py / gains.kd_xy,
        w[2] + ez + pz / gains.kd_z,
    )
