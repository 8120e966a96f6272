"""What the parameters do to the running autopilot: the table's values pushed into the commander, the
attitude and rate controllers, the mixer mode and the built-in modes' position hold, at once.

:func:`apply_params` is called once at start and after every accepted PARAM_SET (so a rate gain set
mid-flight changes the next control step). The rate loop's integrator and filter state are kept. Parameters
that describe the vehicle (``Param.vehicle``) are not read here: changing them changes nothing.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

from sitl.autopilot.param_defaults import failsafe_from_obl_rc_act
from sitl.autopilot.params import ParamTable
from sitl.px4 import modes as pm
from sitl.px4.control import AttitudeControl, AttitudeGains, PositionHold, RateControl, RateGains

__all__ = ["Tunable", "apply_params"]


class Tunable(Protocol):
    """What the parameters set on the autopilot (``AutopilotCore``)."""

    commander: pm.Commander
    att: AttitudeControl
    rate_ctrl: RateControl
    pos_ctrl: PositionHold
    airmode: int
    """MC_AIRMODE."""
    land_speed: float
    """MPC_LAND_SPEED [m/s]."""
    brake_accel: float
    """MPC_ACC_HOR [m/s^2]."""
    thr_mdl_fac: float
    """THR_MDL_FAC the mixer inverts (the rotors keep the vehicle's curve)."""


def _axes(t: ParamTable, pattern: str) -> tuple[float, float, float]:
    return t[pattern.format("ROLL")], t[pattern.format("PITCH")], t[pattern.format("YAW")]


def apply_params(t: ParamTable, ap: Tunable) -> None:
    """Push every behaviour parameter of ``t`` into ``ap``."""
    rmax = _axes(t, "MC_{}RATE_MAX")
    ap.att = AttitudeControl(
        AttitudeGains(
            p=_axes(t, "MC_{}_P"),
            yaw_weight=t["MC_YAW_WEIGHT"],
            rate_max=(math.radians(rmax[0]), math.radians(rmax[1]), math.radians(rmax[2])),
        )
    )
    ap.rate_ctrl.gains = RateGains(
        p=_axes(t, "MC_{}RATE_P"),
        i=_axes(t, "MC_{}RATE_I"),
        d=_axes(t, "MC_{}RATE_D"),
        ff=_axes(t, "MC_{}RATE_FF"),
        k=_axes(t, "MC_{}RATE_K"),
        int_lim=(t["MC_RR_INT_LIM"], t["MC_PR_INT_LIM"], t["MC_YR_INT_LIM"]),
    )
    ap.rate_ctrl.yaw_cutoff_hz = t["MC_YAW_TQ_CUTOFF"]
    ap.airmode = int(t["MC_AIRMODE"])
    ap.commander.params = dataclasses.replace(
        ap.commander.params,
        offboard_loss_timeout=t["COM_OF_LOSS_T"],
        failsafe=failsafe_from_obl_rc_act(int(t["COM_OBL_RC_ACT"])),
        disarm_land=t["COM_DISARM_LAND"],
        disarm_preflight=t["COM_DISARM_PRFLT"],
    )
    pc = ap.pos_ctrl
    pc.kp_pos = (t["MPC_XY_P"], t["MPC_Z_P"])
    pc.kp_vel = (t["MPC_XY_VEL_P_ACC"], t["MPC_Z_VEL_P_ACC"])
    pc.ki_vel_z = t["MPC_Z_VEL_I_ACC"]
    pc.vel_max_xy = min(t["MPC_XY_CRUISE"], t["MPC_XY_VEL_MAX"])
    pc.vel_max_up = t["MPC_Z_VEL_MAX_UP"]
    pc.vel_max_down = t["MPC_Z_VEL_MAX_DN"]
    pc.tilt_max = math.radians(t["MPC_TILTMAX_AIR"])
    ap.land_speed = t["MPC_LAND_SPEED"]
    ap.brake_accel = t["MPC_ACC_HOR"]
    ap.thr_mdl_fac = t["THR_MDL_FAC"]
