"""Position loop of Sec. VI-A: eqs. (48)-(52).

Each axis shapes its position error ``p_e = p_d - p`` like the second-order system (48),
``σ² p̈_e + 2ζσ ṗ_e + p_e = 0``, which gives the commanded acceleration
``p̈ = p̈_d + (2ζ/σ) ṗ_e + p_e/σ²``. The collective thrust follows from (49), the desired reduced attitude from
(50)-(51), and the desired attitude from (52).

The paper leaves two corner cases open; here they are resolved and documented:

* (49) divides by R33(q), which vanishes when the vehicle lies on its side: the divisor is bounded below by
  ``min_r33`` (default 0.2, i.e. up to 5 m g) and the thrust is never negative;
* (51) is undefined without a horizontal acceleration: the axis is then e_x (and φ_red = π if the commanded
  vertical specific force points down).

Beyond the paper: a **linear-drag feed-forward**. (48) shapes the error of a double integrator, but a real
multicopter (and PX4's SIH airframe, SIH_KDV) feels a drag force ``-c v`` roughly linear in the velocity at low
speed; unmodelled, it adds ``c/m`` to (48)'s damping ``2ζ/σ``, so the loop's true damping ratio is
``ζ + σ c / (2 m)`` (the SIH quad-x's σ = 0.6 s, c/m = 1 1/s: 1.2 instead of 0.9, and the 2 m step takes 3.7 s
to 95 % instead of 2.4 s). The commanded acceleration therefore gets ``+ (c/m) v`` (``drag`` = c/m [1/s], from
``[position] linear_drag`` of the vehicle file): the thrust also pushes against the drag, and the closed loop is
(48) as written. ``drag = 0`` (the default, the paper's vehicles) is (48) exactly.
"""

from __future__ import annotations

import math

from tiltlink.control.quat import Quat, Vec3


def commanded_acceleration(
    p: Vec3,
    v: Vec3,
    p_d: Vec3,
    v_d: Vec3,
    a_d: Vec3,
    sigma_xy: float,
    zeta_xy: float,
    sigma_z: float,
    zeta_z: float,
    drag: float = 0.0,
) -> Vec3:
    """Eq. (48) solved for p̈ [m/s²]: ``a_d + (2ζ/σ)(v_d - v) + (p_d - p)/σ²`` per axis (xy share σ, ζ), plus the
    drag feed-forward ``drag · v`` (beyond the paper; ``drag`` = c/m [1/s], 0: (48) exactly)."""
    kp_xy, kd_xy = 1.0 / (sigma_xy * sigma_xy), 2.0 * zeta_xy / sigma_xy
    kp_z, kd_z = 1.0 / (sigma_z * sigma_z), 2.0 * zeta_z / sigma_z
    return (
        a_d[0] + kd_xy * (v_d[0] - v[0]) + kp_xy * (p_d[0] - p[0]) + drag * v[0],
        a_d[1] + kd_xy * (v_d[1] - v[1]) + kp_xy * (p_d[1] - p[1]) + drag * v[1],
        a_d[2] + kd_z * (v_d[2] - v[2]) + kp_z * (p_d[2] - p[2]) + drag * v[2],
    )


def collective_thrust(q: Quat, acc: Vec3, mass: float, gravity: float, min_r33: float = 0.2) -> float:
    """Eq. (49): ``f = m (p̈_z + g) / R33(q)`` [N], with R33 bounded below by ``min_r33`` and f >= 0."""
    q0, q1, q2, q3 = q
    r33 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3  # (3,3) element of R(q), eq. (5)
    f = mass * (acc[2] + gravity) / (r33 if r33 > min_r33 else min_r33)
    return f if f > 0.0 else 0.0


def desired_attitude(acc: Vec3, yaw: float, gravity: float) -> Quat:
    """Eqs. (50)-(52): the attitude whose thrust axis points along ``p̈ + g e_z``, rotated by ``yaw`` about it.

    ``q_d = q_d,yaw ⊗ q_d,red`` in the paper's product (first the reduced attitude, then the yaw rotation
    about the new z axis).
    """
    ax, ay, az = acc
    h = math.hypot(ax, ay)
    phi = math.atan2(h, az + gravity)  # (50)
    if h > 0.0:
        nx, ny = -ay / h, ax / h  # (51)
    else:
        nx, ny = 1.0, 0.0
    s = math.sin(0.5 * phi)
    r0, r1, r2 = math.cos(0.5 * phi), nx * s, ny * s  # q_d,red = (cos φ/2, n sin φ/2), n_z = 0
    y0, y3 = math.cos(0.5 * yaw), math.sin(0.5 * yaw)  # q_d,yaw
    # (52): mul(q_yaw, q_red), eq. (3), with q_yaw = (y0, 0, 0, y3) and q_red = (r0, r1, r2, 0)
    return (y0 * r0, y0 * r1 + y3 * r2, y0 * r2 - y3 * r1, y3 * r0)
