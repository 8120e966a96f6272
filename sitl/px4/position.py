"""PX4's multicopter position controller (mc_pos_control's PositionControl), written fresh for the SITL.

Frames: earth NED [m, m/s, m/s^2], yaw [rad] about NED down. A :class:`TrajectorySetpoint` is PX4's
``trajectory_setpoint``: any of position, velocity and acceleration per axis, NaN where unset, plus yaw and
yaw rate (NaN: unset). The cascade, as PX4 runs it:

- position P (MPC_XY_P, MPC_Z_P) -> velocity, added to the velocity feed-forward; the horizontal velocity is
  limited to MPC_XY_VEL_MAX keeping the part towards the position set point first, the vertical one to
  MPC_Z_VEL_MAX_UP / MPC_Z_VEL_MAX_DN;
- velocity PID (MPC_XY_VEL_P/I/D_ACC, MPC_Z_VEL_P/I/D_ACC, acceleration units) -> acceleration, added to the
  acceleration feed-forward; vertical anti-windup at the thrust limits, horizontal tracking anti-windup;
- acceleration -> thrust: the tilt from the horizontal acceleration against gravity (MPC_ACC_DECOUPLE 1),
  limited to MPC_TILTMAX_AIR; the collective from the vertical acceleration scaled by the hover thrust
  (thrust = hover (1 - a_z / g) / cos tilt), between MPC_THR_MIN and MPC_THR_MAX with MPC_THR_XY_MARG kept
  for horizontal control;
- thrust vector + yaw -> attitude set point (PX4's bodyzToAttitude) and collective thrust 0..1, for the
  attitude and rate loops in sitl.px4.control.

The hover thrust is the vehicle's (``hover_thrust`` argument): PX4 estimates it in flight (MPC_USE_HTE 1), the
parameter MPC_THR_HOVER is only its starting value. Axes with no set point at all hold zero velocity (PX4
switches to its failsafe set point then, which does the same horizontally).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from sitl.px4.control import body_z_to_attitude

__all__ = [
    "MPC_PARAM_NAMES",
    "MPCParams",
    "PositionControl",
    "TrajectorySetpoint",
    "constrain_xy",
    "thrust_to_attitude",
]

GRAVITY = 9.80665
"""CONSTANTS_ONE_G [m/s^2], PX4's hover-thrust scaling."""


@dataclass
class MPCParams:
    """The position controller's and navigator's tunables with PX4's defaults; PX4 names in :data:`MPC_PARAM_NAMES`.

    Mutable on purpose: the controllers read it at every step, so a PARAM_SET that writes a field here acts at
    once.
    """

    xy_p: float = 0.95
    """MPC_XY_P [1/s]."""
    z_p: float = 1.0
    """MPC_Z_P [1/s]."""
    xy_vel_p: float = 1.8
    """MPC_XY_VEL_P_ACC [m/s^2 per m/s]."""
    xy_vel_i: float = 0.4
    """MPC_XY_VEL_I_ACC [m/s^2 per m]."""
    xy_vel_d: float = 0.2
    """MPC_XY_VEL_D_ACC [m/s^2 per m/s^2]."""
    z_vel_p: float = 4.0
    """MPC_Z_VEL_P_ACC."""
    z_vel_i: float = 2.0
    """MPC_Z_VEL_I_ACC."""
    z_vel_d: float = 0.0
    """MPC_Z_VEL_D_ACC."""
    tiltmax_air: float = 45.0
    """MPC_TILTMAX_AIR [deg]."""
    xy_vel_max: float = 12.0
    """MPC_XY_VEL_MAX [m/s]."""
    z_vel_max_up: float = 3.0
    """MPC_Z_VEL_MAX_UP [m/s]."""
    z_vel_max_dn: float = 1.5
    """MPC_Z_VEL_MAX_DN [m/s]."""
    xy_cruise: float = 5.0
    """MPC_XY_CRUISE [m/s]: horizontal speed of the built-in modes (return)."""
    thr_hover: float = 0.5
    """MPC_THR_HOVER [0..1]: the hover-thrust estimator's start value (see the module docstring)."""
    thr_min: float = 0.12
    """MPC_THR_MIN [0..1]."""
    thr_max: float = 1.0
    """MPC_THR_MAX [0..1]."""
    thr_xy_marg: float = 0.3
    """MPC_THR_XY_MARG [0..1]: thrust kept for horizontal control when the vertical demand saturates."""
    acc_hor: float = 3.0
    """MPC_ACC_HOR [m/s^2]: braking deceleration used to place the hold point on entering a built-in mode."""
    tko_speed: float = 1.5
    """MPC_TKO_SPEED [m/s]: climb rate in takeoff."""
    tko_ramp_t: float = 3.0
    """MPC_TKO_RAMP_T [s]: the climb-rate limit ramps from 0 to MPC_TKO_SPEED over this time at liftoff."""
    land_speed: float = 0.7
    """MPC_LAND_SPEED [m/s]: descent rate in land (and the end of return)."""
    takeoff_alt: float = 2.5
    """MIS_TAKEOFF_ALT [m]: takeoff altitude above the current position when NAV_TAKEOFF gives none."""
    alt_acceptance: float = 0.8
    """NAV_MC_ALT_RAD [m]: takeoff is complete within this of its altitude."""

    def get(self, px4_name: str) -> float:
        """The value of a PX4 parameter held here (KeyError for other names)."""
        return float(getattr(self, MPC_PARAM_NAMES[px4_name]))

    def set(self, px4_name: str, value: float) -> None:
        """Write a PX4 parameter held here; takes effect at the next control step."""
        setattr(self, MPC_PARAM_NAMES[px4_name], float(value))


MPC_PARAM_NAMES: dict[str, str] = {
    "MPC_XY_P": "xy_p",
    "MPC_Z_P": "z_p",
    "MPC_XY_VEL_P_ACC": "xy_vel_p",
    "MPC_XY_VEL_I_ACC": "xy_vel_i",
    "MPC_XY_VEL_D_ACC": "xy_vel_d",
    "MPC_Z_VEL_P_ACC": "z_vel_p",
    "MPC_Z_VEL_I_ACC": "z_vel_i",
    "MPC_Z_VEL_D_ACC": "z_vel_d",
    "MPC_TILTMAX_AIR": "tiltmax_air",
    "MPC_XY_VEL_MAX": "xy_vel_max",
    "MPC_Z_VEL_MAX_UP": "z_vel_max_up",
    "MPC_Z_VEL_MAX_DN": "z_vel_max_dn",
    "MPC_XY_CRUISE": "xy_cruise",
    "MPC_THR_HOVER": "thr_hover",
    "MPC_THR_MIN": "thr_min",
    "MPC_THR_MAX": "thr_max",
    "MPC_THR_XY_MARG": "thr_xy_marg",
    "MPC_ACC_HOR": "acc_hor",
    "MPC_TKO_SPEED": "tko_speed",
    "MPC_TKO_RAMP_T": "tko_ramp_t",
    "MPC_LAND_SPEED": "land_speed",
    "MIS_TAKEOFF_ALT": "takeoff_alt",
    "NAV_MC_ALT_RAD": "alt_acceptance",
}
"""PX4 parameter name -> :class:`MPCParams` field (all REAL32 parameters in PX4)."""
assert set(MPC_PARAM_NAMES.values()) == {f.name for f in dataclasses.fields(MPCParams)}


def _nan3() -> np.ndarray:
    return np.full(3, math.nan)


@dataclass
class TrajectorySetpoint:
    """PX4's trajectory_setpoint: NED position [m], velocity [m/s], acceleration [m/s^2]; NaN = not set."""

    position: np.ndarray = field(default_factory=_nan3)
    velocity: np.ndarray = field(default_factory=_nan3)
    acceleration: np.ndarray = field(default_factory=_nan3)
    yaw: float = math.nan
    """[rad]; NaN: keep the last yaw set point."""
    yawspeed: float = math.nan
    """[rad/s]; NaN: none."""


def constrain_xy(v0: np.ndarray, v1: np.ndarray, max_norm: float) -> np.ndarray:
    """v0 + v1 limited to ``max_norm``, keeping as much of v0 as possible (PX4's ControlMath::constrainXY)."""
    total = v0 + v1
    if float(np.linalg.norm(total)) <= max_norm:
        return total
    n0 = float(np.linalg.norm(v0))
    if n0 >= max_norm:
        return v0 / n0 * max_norm if n0 > 0.0 else np.zeros(2)
    n1 = float(np.linalg.norm(v1))
    if n1 < 1e-9:
        return v0
    # the s in [0, 1] with |v0 + s v1| = max_norm
    a = n1 * n1
    b = 2.0 * float(np.dot(v0, v1))
    c = n0 * n0 - max_norm * max_norm
    s = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    return v0 + s * v1


def _limit_tilt(body_z: np.ndarray, tilt_max: float) -> np.ndarray:
    """``body_z`` (unit, NED "up" = (0, 0, 1) here as PX4 writes it) tilted at most ``tilt_max`` [rad] from up."""
    up = np.array([0.0, 0.0, 1.0])
    cos_t = float(np.clip(np.dot(body_z, up), -1.0, 1.0))
    angle = math.acos(cos_t)
    if angle <= tilt_max:
        return body_z
    horiz = body_z - cos_t * up
    nh = float(np.linalg.norm(horiz))
    if nh < 1e-9:
        return up.copy()
    return math.cos(tilt_max) * up + math.sin(tilt_max) * horiz / nh


def thrust_to_attitude(thrust_ned: np.ndarray, yaw: float) -> tuple[np.ndarray, float]:
    """(attitude set point q body -> NED, collective thrust 0..1) for a thrust vector (NED, normalized)."""
    norm = float(np.linalg.norm(thrust_ned))
    body_z = -thrust_ned / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])
    return body_z_to_attitude(body_z, yaw), norm


class PositionControl:
    """PX4's PositionControl (see the module docstring); one instance per vehicle, stateful (integrators)."""

    def __init__(self, params: MPCParams, hover_thrust: float) -> None:
        """``hover_thrust`` [0..1]: the collective that balances gravity (PX4's hover-thrust estimate)."""
        self.params = params
        self.hover_thrust = hover_thrust
        self.vel_int = np.zeros(3)
        self.yaw_sp = math.nan
        self.vel_sp = np.zeros(3)
        """The last velocity set point [m/s] NED (what PX4 reports in POSITION_TARGET_LOCAL_NED)."""
        self._last_vel: np.ndarray | None = None
        self._vel_dot = np.zeros(3)

    def reset(self) -> None:
        """Forget integrators, the acceleration estimate and the held yaw."""
        self.vel_int = np.zeros(3)
        self.yaw_sp = math.nan
        self._last_vel = None
        self._vel_dot = np.zeros(3)

    def update(
        self,
        sp: TrajectorySetpoint,
        pos: np.ndarray,
        vel: np.ndarray,
        yaw: float,
        dt: float,
        speed_up: float | None = None,
        speed_xy: float | None = None,
        landed: bool = False,
    ) -> tuple[np.ndarray, float, float]:
        """(attitude set point q body -> NED, collective thrust 0..1, yaw-rate feed-forward [rad/s]).

        ``pos``, ``vel``: the vehicle's NED state; ``yaw`` [rad]; ``dt`` [s]; ``speed_up`` [m/s] a tighter
        climb-rate limit than MPC_Z_VEL_MAX_UP (takeoff), ``speed_xy`` [m/s] a tighter horizontal one than
        MPC_XY_VEL_MAX (return); ``landed`` keeps the integrators at zero.
        """
        prm = self.params
        self._estimate_acceleration(vel, dt)
        pos_sp = np.array(sp.position, float)
        vel_ff = np.array(sp.velocity, float)
        acc_ff = np.array(sp.acceleration, float)
        # axes without any set point: hold zero velocity
        for axes in ((0, 1), (2,)):
            if not any(math.isfinite(pos_sp[i]) or math.isfinite(vel_ff[i]) or math.isfinite(acc_ff[i]) for i in axes):
                vel_ff[list(axes)] = 0.0
        # position P -> velocity
        gains_pos = np.array([prm.xy_p, prm.xy_p, prm.z_p])
        vel_from_pos = (pos_sp - pos) * gains_pos
        vel_sp = np.where(np.isfinite(vel_ff), vel_ff, 0.0) + np.where(np.isfinite(vel_from_pos), vel_from_pos, 0.0)
        vel_sp = np.where(np.isfinite(vel_ff) | np.isfinite(vel_from_pos), vel_sp, math.nan)
        vp = np.where(np.isfinite(vel_from_pos), vel_from_pos, 0.0)
        if math.isfinite(vel_sp[0]) and math.isfinite(vel_sp[1]):
            xy_max = prm.xy_vel_max if speed_xy is None else min(speed_xy, prm.xy_vel_max)
            vel_sp[:2] = constrain_xy(vp[:2], vel_sp[:2] - vp[:2], xy_max)
        up = prm.z_vel_max_up if speed_up is None else min(speed_up, prm.z_vel_max_up)
        if math.isfinite(vel_sp[2]):
            vel_sp[2] = min(max(vel_sp[2], -up), prm.z_vel_max_dn)
        self.vel_sp = np.where(np.isfinite(vel_sp), vel_sp, 0.0)
        # velocity PID -> acceleration
        gp = np.array([prm.xy_vel_p, prm.xy_vel_p, prm.z_vel_p])
        gi = np.array([prm.xy_vel_i, prm.xy_vel_i, prm.z_vel_i])
        gd = np.array([prm.xy_vel_d, prm.xy_vel_d, prm.z_vel_d])
        self.vel_int[2] = min(max(self.vel_int[2], -GRAVITY), GRAVITY)
        vel_err = vel_sp - vel
        acc_from_vel = vel_err * gp + self.vel_int - self._vel_dot * gd
        acc_sp = np.where(np.isfinite(acc_ff), acc_ff, 0.0) + np.where(np.isfinite(acc_from_vel), acc_from_vel, 0.0)
        thr_sp = self._acceleration_to_thrust(acc_sp)
        # vertical anti-windup at the thrust limits
        if (thr_sp[2] >= -prm.thr_min and vel_err[2] >= 0.0) or (thr_sp[2] <= -prm.thr_max and vel_err[2] <= 0.0):
            vel_err[2] = 0.0
        # vertical first, keeping a horizontal margin; then what is left horizontally
        xy_norm = float(np.linalg.norm(thr_sp[:2]))
        allocated_xy = min(xy_norm, prm.thr_xy_marg)
        thr_sp[2] = max(thr_sp[2], -math.sqrt(max(prm.thr_max**2 - allocated_xy**2, 0.0)))
        thr_xy_max = math.sqrt(max(prm.thr_max**2 - thr_sp[2] ** 2, 0.0))
        if xy_norm > thr_xy_max:
            thr_sp[:2] *= thr_xy_max / xy_norm
        # horizontal tracking anti-windup (the integrator unwinds what the saturation took away)
        acc_xy_produced = thr_sp[:2] * (GRAVITY / self.hover_thrust)
        acc_xy = acc_sp[:2]
        saturated = float(np.dot(acc_xy, acc_xy)) > float(np.dot(acc_xy_produced, acc_xy_produced))
        acc_lim = acc_xy_produced if saturated else acc_xy
        arw = 2.0 / prm.xy_vel_p if prm.xy_vel_p > 0.0 else 0.0
        vel_err[:2] = vel_err[:2] - arw * (acc_xy - acc_lim)
        vel_err = np.where(np.isfinite(vel_err), vel_err, 0.0)
        if landed:
            self.vel_int = np.zeros(3)
        elif dt > 0.0:
            self.vel_int = self.vel_int + vel_err * gi * dt
        # yaw: the set point, else the last one (advanced by the yaw rate), else the current heading
        yawspeed = float(sp.yawspeed) if math.isfinite(sp.yawspeed) else 0.0
        if math.isfinite(sp.yaw):
            self.yaw_sp = float(sp.yaw)
        elif not math.isfinite(self.yaw_sp):
            self.yaw_sp = yaw
        elif yawspeed != 0.0 and dt > 0.0:
            self.yaw_sp = math.remainder(self.yaw_sp + yawspeed * dt, 2.0 * math.pi)
        q_sp, thrust = thrust_to_attitude(thr_sp, self.yaw_sp)
        return q_sp, min(thrust, 1.0), yawspeed

    def _acceleration_to_thrust(self, acc_sp: np.ndarray) -> np.ndarray:
        """Thrust vector (NED, normalized) for an acceleration set point (MPC_ACC_DECOUPLE 1)."""
        prm = self.params
        body_z = np.array([-acc_sp[0], -acc_sp[1], GRAVITY])
        body_z = _limit_tilt(body_z / np.linalg.norm(body_z), math.radians(prm.tiltmax_air))
        thrust_ned_z = acc_sp[2] * (self.hover_thrust / GRAVITY) - self.hover_thrust
        collective = min(thrust_ned_z / max(float(body_z[2]), 1e-3), -prm.thr_min)
        return body_z * collective

    def _estimate_acceleration(self, vel: np.ndarray, dt: float) -> None:
        """Velocity derivative [m/s^2], low-passed at 5 Hz (PX4's MPC_VELD_LP)."""
        if self._last_vel is not None and dt > 0.0:
            raw = (vel - self._last_vel) / dt
            alpha = dt / (dt + 1.0 / (2.0 * math.pi * 5.0))
            self._vel_dot = self._vel_dot + alpha * (raw - self._vel_dot)
        self._last_vel = np.array(vel, float)
