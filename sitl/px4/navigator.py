"""PX4's navigator, reduced to the AUTO modes this SITL flies: their set points for the position controller.

Pure: state NED [m, m/s], yaw [rad], time [s] in; a :class:`~sitl.px4.position.TrajectorySetpoint` out.

- AUTO.TAKEOFF (navigator/takeoff): the target is planned when the mode is entered, at the current horizontal
  position: NAV_TAKEOFF's param7 (altitude AMSL) if finite, else MIS_TAKEOFF_ALT above the current position
  ("Using default takeoff altitude"); never below the current altitude ("Already higher than takeoff
  altitude"); param4 yaw if finite, else the current heading. While armed it climbs at MPC_TKO_SPEED (the limit
  ramps up over MPC_TKO_RAMP_T from liftoff); within NAV_MC_ALT_RAD of the altitude the mode is complete and
  the commander switches to AUTO.LOITER, holding the takeoff point.
- AUTO.LOITER / POSCTL: hold where the vehicle comes to rest after braking at MPC_ACC_HOR (or the takeoff point).
- AUTO.LAND: hold the horizontal position, descend at MPC_LAND_SPEED.
- AUTO.RTL: fly to above home at the current altitude (no climb to RTL_RETURN_ALT), then land.
On the ground a hold or land set point means idle motors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sitl.px4 import modes as pm
from sitl.px4.position import MPCParams, TrajectorySetpoint

__all__ = ["NavSetpoint", "Navigator"]


@dataclass
class NavSetpoint:
    """What the navigator asks of the position controller for one step."""

    setpoint: TrajectorySetpoint = field(default_factory=TrajectorySetpoint)
    speed_up: float | None = None
    """A climb-rate limit tighter than MPC_Z_VEL_MAX_UP [m/s] (takeoff), or None."""
    speed_xy: float | None = None
    """A horizontal speed limit tighter than MPC_XY_VEL_MAX [m/s] (return: MPC_XY_CRUISE), or None."""
    idle: bool = False
    """On the ground with nothing to climb to: motors at idle, controllers reset."""
    completed: bool = False
    """The mode has finished (takeoff reached its altitude): the commander moves on to AUTO.LOITER."""


class Navigator:
    """Set points of the AUTO modes; call :meth:`enter` on every mode change, :meth:`update` every step."""

    def __init__(self, params: MPCParams, home_alt_amsl: float) -> None:
        """``home_alt_amsl`` [m]: the altitude of the local origin (the start point) above mean sea level."""
        self.params = params
        self.home_alt_amsl = home_alt_amsl
        self.hold_p = np.zeros(3)
        self.hold_yaw = 0.0
        self.takeoff_p: np.ndarray | None = None
        """The planned takeoff point (NED) while AUTO.TAKEOFF runs, else None."""
        self.texts: list[tuple[int, str]] = []
        """(MAV_SEVERITY, text) for the ground; the caller drains it."""
        self._planned: tuple[float, float] | None = None
        self._rtl_landing = False
        self._ramp_t0: float | None = None
        self._takeoff_done = False

    @property
    def rtl_landing(self) -> bool:
        """Whether AUTO.RTL has arrived above home and is descending."""
        return self._rtl_landing

    # -- commands -------------------------------------------------------------------------------------------
    def request_takeoff(self, alt_amsl: float, yaw: float) -> None:
        """NAV_TAKEOFF's param7 [m AMSL] and param4 [rad] (NaN: the defaults), used when AUTO.TAKEOFF starts."""
        self._planned = (alt_amsl, yaw)

    def _plan_takeoff(self, p: np.ndarray, yaw_now: float) -> None:
        alt_amsl, yaw = self._planned if self._planned is not None else (math.nan, math.nan)
        self._planned = None
        here_amsl = self.home_alt_amsl - float(p[2])
        if math.isfinite(alt_amsl):
            target = alt_amsl
        else:
            target = here_amsl + self.params.takeoff_alt
            self.texts.append((pm.SEVERITY_INFO, f"Using default takeoff altitude: {self.params.takeoff_alt:.1f} m"))
        if target < here_amsl:
            target = here_amsl
            self.texts.append((pm.SEVERITY_CRITICAL, "Already higher than takeoff altitude"))
        self.takeoff_p = np.array([p[0], p[1], self.home_alt_amsl - target])
        self.hold_yaw = float(yaw) if math.isfinite(yaw) else yaw_now
        self._ramp_t0 = None
        self._takeoff_done = False

    # -- modes ----------------------------------------------------------------------------------------------
    def enter(self, mode: pm.Mode, p: np.ndarray, v: np.ndarray, yaw: float) -> None:
        """A new mode starts at position ``p`` [m], velocity ``v`` [m/s] NED, heading ``yaw`` [rad]."""
        finished_takeoff = self._takeoff_done and self.takeoff_p is not None
        self._rtl_landing = False
        if mode == pm.AUTO_TAKEOFF:
            self._plan_takeoff(p, yaw)
            return
        if finished_takeoff and mode == pm.AUTO_LOITER:
            self.hold_p = np.array(self.takeoff_p, float)  # PX4 loiters at the takeoff set point
        else:
            self.hold_p = p + v * np.abs(v) / (2.0 * max(self.params.acc_hor, 0.1))
            self.hold_yaw = yaw
        self.takeoff_p = None
        self._takeoff_done = False

    def update(self, mode: pm.Mode, p: np.ndarray, v: np.ndarray, t: float, landed: bool) -> NavSetpoint:
        """The set point for one step of an armed vehicle in ``mode`` at time ``t`` [s]."""
        prm = self.params
        sp = TrajectorySetpoint(yaw=self.hold_yaw)
        if mode == pm.AUTO_TAKEOFF and self.takeoff_p is not None:
            target = self.takeoff_p
            sp.position = target.copy()
            if self._ramp_t0 is None:
                self._ramp_t0 = t
            ramp = 1.0 if prm.tko_ramp_t <= 0.0 else min(1.0, (t - self._ramp_t0) / prm.tko_ramp_t)
            done = not self._takeoff_done and float(p[2]) <= float(target[2]) + prm.alt_acceptance
            if done:
                self._takeoff_done = True
            idle = landed and float(target[2]) > -0.1
            return NavSetpoint(sp, max(prm.tko_speed * ramp, 0.05), None, idle, done)
        target = self.hold_p.copy()
        if mode == pm.AUTO_RTL:
            target[:2] = 0.0
            if not self._rtl_landing and float(np.linalg.norm(p[:2])) < 0.5 and float(np.linalg.norm(v)) < 0.5:
                self._rtl_landing = True
            sp.position = target
            if self._rtl_landing:
                sp.position = np.array([target[0], target[1], math.nan])
                sp.velocity = np.array([math.nan, math.nan, prm.land_speed])
            else:
                sp.velocity = np.full(3, math.nan)
        elif mode == pm.AUTO_LAND:
            sp.position = np.array([target[0], target[1], math.nan])
            sp.velocity = np.array([math.nan, math.nan, prm.land_speed])
        else:
            sp.position = target
        descending = math.isfinite(sp.velocity[2])
        idle = landed and (descending or float(target[2]) > -0.1)
        return NavSetpoint(sp, None, prm.xy_cruise, idle, False)
