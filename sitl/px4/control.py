"""PX4-like multicopter control for the SITL's autopilot role: attitude P (mc_att_control), rate PID
(mc_rate_control) and a small position hold for the built-in failsafe modes. Pure numpy/float code.

Frames are PX4's: earth NED, body FRD; quaternions Hamilton (w, x, y, z) body -> earth. Torques are PX4's
normalized controls (see sitl.px4.mixer for their physical meaning); thrust is normalized collective 0..1.

Gains default to PX4's (MC_ROLL_P 6.5, MC_PITCH_P 6.5, MC_YAW_P 2.8, MC_YAW_WEIGHT 0.4, MC_ROLLRATE_P 0.15,
I 0.2, D 0.003, MC_YAWRATE_P 0.2, I 0.1, rate limits 220/220/200 deg/s, integrator limits 0.3). The rate
gains are scaled by J / (J_ref * a / a_ref) per axis, where a is the physical torque of one unit of normalized
control: the reference is PX4's SIH quad-x (J = 0.025/0.025/0.03 kg m^2, L = 0.2 m, T_max = 5 N, kappa = 0.02),
the airframe PX4's defaults are tuned for, so any vehicle gets the same closed-loop rate dynamics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "AttitudeControl",
    "AttitudeGains",
    "PositionHold",
    "RateControl",
    "RateGains",
    "quat_from_two_vectors",
    "quat_mul",
    "scaled_rate_gains",
]

_REF_INERTIA = np.array([0.025, 0.025, 0.03])
#: N m per unit of normalized control on the SIH quad-x, as PX4 scales it (px4-observed.md): 2 sqrt(2) 0.2 m 5 N
_REF_AUTHORITY = np.array([2.0 * math.sqrt(2.0) * 0.2 * 5.0, 2.0 * math.sqrt(2.0) * 0.2 * 5.0, 4 * 0.02 * 5.0])


# -- quaternions (Hamilton, w x y z) ---------------------------------------------------------------------
def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (x) b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) v."""
    return quat_mul(quat_mul(q, np.array([0.0, *v])), quat_conj(q))[1:]


def dcm_z(q: np.ndarray) -> np.ndarray:
    """Third column of R(q): the body z axis in the earth frame."""
    w, x, y, z = q
    return np.array([2 * (w * y + x * z), 2 * (y * z - w * x), w * w - x * x - y * y + z * z])


def quat_from_two_vectors(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Shortest-arc rotation taking direction src to direction dst (matrix::Quaternion(src, dst))."""
    a = src / np.linalg.norm(src)
    b = dst / np.linalg.norm(dst)
    cr = np.cross(a, b)
    dt = float(np.dot(a, b))
    if dt < -1.0 + 1e-9:  # opposite: rotate pi about any axis orthogonal to a
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis = axis / np.linalg.norm(axis)
        return np.array([0.0, *axis])
    q = np.array([1.0 + dt, *cr])
    return q / np.linalg.norm(q)


def yaw_of(q: np.ndarray) -> float:
    """Yaw angle [rad] of a body -> NED quaternion (ZYX Euler)."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def euler_of(q: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad], ZYX Euler angles as MAVLink ATTITUDE reports them."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch, yaw_of(q)


# -- attitude ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AttitudeGains:
    """mc_att_control parameters."""

    p: tuple[float, float, float] = (6.5, 6.5, 2.8)
    """(MC_ROLL_P, MC_PITCH_P, MC_YAW_P) [1/s]."""
    yaw_weight: float = 0.4
    """MC_YAW_WEIGHT [-]."""
    rate_max: tuple[float, float, float] = (math.radians(220.0), math.radians(220.0), math.radians(200.0))
    """(MC_ROLLRATE_MAX, MC_PITCHRATE_MAX, MC_YAWRATE_MAX) [rad/s]."""


class AttitudeControl:
    """PX4's AttitudeControl::update (Brescianini, Hehn, D'Andrea 2013 report): tilt first, yaw weighted."""

    def __init__(self, gains: AttitudeGains | None = None) -> None:
        self.gains = gains or AttitudeGains()
        w = min(max(self.gains.yaw_weight, 0.0), 1.0)
        self._yaw_w = w
        k = np.array(self.gains.p, dtype=float)
        k[2] = k[2] / w if w > 1e-4 else 0.0
        self._k = k
        self._rate_max = np.array(self.gains.rate_max, dtype=float)

    def update(self, q: np.ndarray, qd: np.ndarray, yawspeed_ff: float = 0.0) -> np.ndarray:
        """Body-rate setpoint [rad/s] FRD for attitude q and setpoint qd (both body -> NED).

        ``yawspeed_ff`` [rad/s] is the earth-frame yaw-rate feed-forward.
        """
        e_z = dcm_z(q)
        e_z_d = dcm_z(qd)
        qd_red = quat_from_two_vectors(e_z, e_z_d)
        if abs(qd_red[1]) > 1.0 - 1e-5 or abs(qd_red[2]) > 1.0 - 1e-5:
            qd_red = qd.copy()  # 180 deg tilt: the reduced attitude is ill defined, use the full one
        else:
            qd_red = quat_mul(qd_red, q)
        q_mix = quat_mul(quat_conj(qd_red), qd)
        if q_mix[0] < 0.0:
            q_mix = -q_mix
        w0 = min(max(q_mix[0], -1.0), 1.0)
        w3 = min(max(q_mix[3], -1.0), 1.0)
        yw = self._yaw_w
        qd_w = quat_mul(qd_red, np.array([math.cos(yw * math.acos(w0)), 0.0, 0.0, math.sin(yw * math.asin(w3))]))
        qe = quat_mul(quat_conj(q), qd_w)
        if qe[0] < 0.0:
            qe = -qe
        rate_sp = 2.0 * qe[1:] * self._k
        if math.isfinite(yawspeed_ff) and yawspeed_ff != 0.0:
            rate_sp = rate_sp + quat_rotate(quat_conj(q), np.array([0.0, 0.0, 1.0])) * yawspeed_ff
        return np.clip(rate_sp, -self._rate_max, self._rate_max)


# -- rates ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RateGains:
    """mc_rate_control parameters, normalized torque per rad/s (PX4 defaults before inertia scaling)."""

    p: tuple[float, float, float] = (0.15, 0.15, 0.2)
    i: tuple[float, float, float] = (0.2, 0.2, 0.1)
    d: tuple[float, float, float] = (0.003, 0.003, 0.0)
    ff: tuple[float, float, float] = (0.0, 0.0, 0.0)
    k: tuple[float, float, float] = (1.0, 1.0, 1.0)
    int_lim: tuple[float, float, float] = (0.3, 0.3, 0.3)

    def scaled(self, factor: np.ndarray) -> RateGains:
        """Gains with p, i, d, ff multiplied per axis by ``factor`` (integrator limits unchanged)."""

        def mul(v: tuple[float, float, float]) -> tuple[float, float, float]:
            return (float(v[0] * factor[0]), float(v[1] * factor[1]), float(v[2] * factor[2]))

        return RateGains(mul(self.p), mul(self.i), mul(self.d), mul(self.ff), self.k, self.int_lim)


def scaled_rate_gains(inertia: tuple[float, float, float], authority: np.ndarray, base: RateGains) -> RateGains:
    """PX4 defaults scaled to a vehicle: factor_j = (J_j / J_ref_j) / (a_j / a_ref_j).

    ``authority`` = physical torque per unit normalized control [N m] (Px4Mixer.torque_authority()).
    """
    factor = (np.asarray(inertia, float) / _REF_INERTIA) / (np.asarray(authority, float) / _REF_AUTHORITY)
    return base.scaled(factor)


@dataclass
class RateControl:
    """PX4's RateControl: torque = K (P e + I + D (-d omega/dt)) + FF rate_sp, anti-windup as PX4."""

    gains: RateGains = field(default_factory=RateGains)
    integral: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _last_rate: np.ndarray | None = None
    yaw_cutoff_hz: float = 0.0
    """MC_YAW_TQ_CUTOFF [Hz]: first-order low-pass on the yaw torque output, as mc_rate_control (0: off)."""
    _yaw_lp: float = 0.0

    def reset(self) -> None:
        self.integral = np.zeros(3)
        self._last_rate = None
        self._yaw_lp = 0.0

    def update(self, rate: np.ndarray, rate_sp: np.ndarray, dt: float, landed: bool) -> np.ndarray:
        """Normalized torque (roll, pitch, yaw) from body rate and setpoint [rad/s] FRD over dt [s]."""
        g = self.gains
        p, i, d = np.array(g.p), np.array(g.i), np.array(g.d)
        ff, k, lim = np.array(g.ff), np.array(g.k), np.array(g.int_lim)
        err = rate_sp - rate
        accel = np.zeros(3) if self._last_rate is None or dt <= 0.0 else (rate - self._last_rate) / dt
        self._last_rate = rate.copy()
        torque = k * (p * err + self.integral - d * accel) + ff * rate_sp
        if not landed and dt > 0.0:
            # PX4: shrink the integration for large errors, do not integrate into saturation
            i_factor = np.clip(1.0 - (err / math.radians(400.0)) ** 2, 0.0, 1.0)
            new = self.integral + i_factor * i * err * dt
            self.integral = np.clip(new, -lim, lim)
        elif landed:
            self.integral = np.zeros(3)
        torque = np.clip(torque, -1.0, 1.0)
        if self.yaw_cutoff_hz > 0.0 and dt > 0.0:
            # y += a (x - y), a = dt / (dt + 1 / (2 pi fc)): PX4's AlphaFilter on the yaw torque
            y = self._yaw_lp  # from 0 after a reset (arming)
            y += dt / (dt + 1.0 / (2.0 * math.pi * self.yaw_cutoff_hz)) * (float(torque[2]) - y)
            self._yaw_lp = y
            torque[2] = y
        return torque


# -- position hold for the built-in modes ----------------------------------------------------------------
@dataclass
class PositionHold:
    """A small cascaded P/PI position -> velocity -> acceleration loop (MPC-like), NED.

    Produces an attitude setpoint (q body -> NED) and a normalized collective thrust for the attitude loop.
    """

    mass: float
    """[kg]"""
    gravity: float
    """[m/s^2]"""
    max_total_thrust: float
    """n u_max [N]: normalized thrust 1."""
    kp_pos: tuple[float, float] = (0.95, 1.0)
    """(MPC_XY_P, MPC_Z_P) [1/s]."""
    kp_vel: tuple[float, float] = (1.8, 4.0)
    """(MPC_XY_VEL_P_ACC, MPC_Z_VEL_P_ACC) [1/s]."""
    ki_vel_z: float = 2.0
    """MPC_Z_VEL_I_ACC [1/s^2]."""
    vel_max_xy: float = 5.0
    """MPC_XY_CRUISE [m/s]."""
    vel_max_up: float = 3.0
    """MPC_Z_VEL_MAX_UP [m/s]."""
    vel_max_down: float = 1.0
    """MPC_Z_VEL_MAX_DN [m/s]."""
    tilt_max: float = math.radians(45.0)
    """MPC_TILTMAX_AIR [rad]."""
    _int_z: float = 0.0

    def reset(self) -> None:
        self._int_z = 0.0

    def update(
        self,
        p: np.ndarray,
        v: np.ndarray,
        p_sp: np.ndarray,
        yaw_sp: float,
        dt: float,
        vz_sp: float | None = None,
    ) -> tuple[np.ndarray, float]:
        """(attitude setpoint q, normalized thrust) to reach p_sp [m] NED with heading yaw_sp [rad].

        ``vz_sp`` [m/s] (down positive) overrides the vertical position loop (used to land).
        """
        e = p_sp - p
        vel_sp = np.empty(3)
        vel_sp[:2] = self.kp_pos[0] * e[:2]
        nxy = float(np.linalg.norm(vel_sp[:2]))
        if nxy > self.vel_max_xy:
            vel_sp[:2] *= self.vel_max_xy / nxy
        vel_sp[2] = self.kp_pos[1] * e[2] if vz_sp is None else vz_sp
        vel_sp[2] = min(max(vel_sp[2], -self.vel_max_up), self.vel_max_down)
        ev = vel_sp - v
        acc = np.empty(3)
        acc[:2] = self.kp_vel[0] * ev[:2]
        self._int_z = min(max(self._int_z + self.ki_vel_z * ev[2] * dt, -3.0), 3.0)
        acc[2] = self.kp_vel[1] * ev[2] + self._int_z
        # specific force needed (NED): a - g, g = (0, 0, +g); thrust along -body z
        f = self.mass * (acc - np.array([0.0, 0.0, self.gravity]))
        f[2] = min(f[2], -0.1 * self.mass * self.gravity)  # keep pushing up a little
        # tilt limit
        horiz = float(np.linalg.norm(f[:2]))
        max_h = -f[2] * math.tan(self.tilt_max)
        if horiz > max_h:
            f[:2] *= max_h / horiz
        body_z = -f / np.linalg.norm(f)
        thrust = min(float(np.linalg.norm(f)) / self.max_total_thrust, 1.0)
        return body_z_to_attitude(body_z, yaw_sp), thrust


def body_z_to_attitude(body_z: np.ndarray, yaw: float) -> np.ndarray:
    """Attitude whose body z axis (NED) is body_z and whose heading is yaw (PX4's bodyzToAttitude)."""
    z = body_z / np.linalg.norm(body_z)
    y_c = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    x = np.cross(y_c, z)
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0])
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    r = np.column_stack([x, y, z])
    return quat_from_dcm(r)


def quat_from_dcm(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of a rotation matrix."""
    tr = float(np.trace(r))
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s])
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        q = np.array([(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s])
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        q = np.array([(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s])
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        q = np.array([(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s])
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0.0 else -q
