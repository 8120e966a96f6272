"""The SITL autopilot's parameter table with its defaults, under PX4's names and types.

Values come from the vehicle file: the ``[sim.autopilot]`` tunables (att_p -> MC_ROLL_P/MC_PITCH_P/MC_YAW_P,
rate_* -> MC_*RATE_*, com_of_loss_t -> COM_OF_LOSS_T, ...), the rotors (CA_ROTORn_*), the rigid body (SIH_*),
and PX4's own defaults for the rest (MPC_*, MIS_TAKEOFF_ALT). A rate gain reports what the SITL's rate loop
uses, in PX4's normalized-torque units: PX4's defaults scaled to the vehicle (sitl.px4.control) unless
``scale_rate_gains`` is false; for the SIH quad-x the scale is 1 and the values are PX4's SIH airframe's.

CA_ROTORn_* are in PX4's body FRD frame, in the vehicle file's rotor order (PX4's output order): PX = x,
PY = -y (the file's y points left), PZ = 0, axis (0, 0, -1), KM = +km for a counter-clockwise rotor and -km
for a clockwise one (PX4's sign rule: SIH quad-x front-right and rear-left, both CCW, have +0.05), CT the
thrust at full output [N] unless the file sets ``ca_ct``.
"""

from __future__ import annotations

import math

from sitl.autopilot.params import Param, ParamTable
from sitl.config import VehicleParams
from sitl.px4 import modes as pm
from sitl.px4.control import AttitudeGains, RateGains
from tiltlink.wire.params import INT32, REAL32

__all__ = ["COM_OBL_RC_ACT", "MPC_DEFAULTS", "build_params", "failsafe_from_obl_rc_act"]

COM_OBL_RC_ACT = {
    0: "position", 1: "altitude", 2: "manual", 3: "return", 4: "land", 5: "hold", 6: "terminate", 7: "disarm",
}  # fmt: skip
"""PX4's COM_OBL_RC_ACT values (offboard loss action while RC is available; without RC, as here, PX4 falls
back further: observed with 0 (position), it returned)."""

_OBL_ACTION = {
    0: pm.FailsafeAction.RTL, 1: pm.FailsafeAction.RTL, 2: pm.FailsafeAction.RTL,  # stick modes, no RC: return
    3: pm.FailsafeAction.RTL, 4: pm.FailsafeAction.LAND, 5: pm.FailsafeAction.HOLD,
    6: pm.FailsafeAction.DISARM, 7: pm.FailsafeAction.DISARM,  # terminate: the SITL stops the motors
}  # fmt: skip
_OBL_FROM_ACTION = {pm.FailsafeAction.RTL: 0, pm.FailsafeAction.LAND: 4, pm.FailsafeAction.HOLD: 5,
                    pm.FailsafeAction.DISARM: 7}  # fmt: skip

MPC_DEFAULTS: dict[str, tuple[float, float, float, str]] = {
    "MPC_XY_P": (0.95, 0.0, 2.0, "1/s"),
    "MPC_Z_P": (1.0, 0.1, 1.5, "1/s"),
    "MPC_XY_VEL_P_ACC": (1.8, 1.2, 5.0, "1/s"),
    "MPC_XY_VEL_I_ACC": (0.4, 0.0, 60.0, "1/s^2"),
    "MPC_XY_VEL_D_ACC": (0.2, 0.1, 2.0, "-"),
    "MPC_Z_VEL_P_ACC": (4.0, 2.0, 15.0, "1/s"),
    "MPC_Z_VEL_I_ACC": (2.0, 0.2, 3.0, "1/s^2"),
    "MPC_Z_VEL_D_ACC": (0.0, 0.0, 2.0, "-"),
    "MPC_TILTMAX_AIR": (45.0, 20.0, 89.0, "deg"),
    "MPC_TILTMAX_LND": (12.0, 5.0, 89.0, "deg"),
    "MPC_THR_MIN": (0.12, 0.05, 0.5, "-"),
    "MPC_THR_MAX": (1.0, 0.0, 1.0, "-"),
    "MPC_XY_VEL_MAX": (12.0, 0.0, 20.0, "m/s"),
    "MPC_Z_VEL_MAX_UP": (3.0, 0.5, 8.0, "m/s"),
    "MPC_Z_VEL_MAX_DN": (1.5, 0.5, 4.0, "m/s"),
    "MPC_XY_CRUISE": (5.0, 3.0, 20.0, "m/s"),
    "MPC_LAND_SPEED": (0.7, 0.6, 10.0, "m/s"),
    "MPC_ACC_HOR": (3.0, 2.0, 15.0, "m/s^2"),
    "MPC_THR_XY_MARG": (0.3, 0.0, 0.5, "norm"),
    "MPC_TKO_SPEED": (1.5, 1.0, 5.0, "m/s"),
    "MPC_TKO_RAMP_T": (3.0, 0.0, 5.0, "s"),
    "NAV_MC_ALT_RAD": (0.8, 0.05, 200.0, "m"),
}
"""PX4's multicopter position-controller defaults, min and max as in PX4 main's
src/modules/mc_pos_control/multicopter_position_control_{gain,limits}_params.yaml (value, min, max, unit).
Read by the built-in modes' hold controller (sitl.autopilot.tuning) and by the position controller."""


def failsafe_from_obl_rc_act(value: int) -> pm.FailsafeAction:
    """The SITL's offboard-loss action for a COM_OBL_RC_ACT value (see :data:`COM_OBL_RC_ACT`)."""
    return _OBL_ACTION.get(int(value), pm.FailsafeAction.RTL)


def _real(name: str, value: float, lo: float = -math.inf, hi: float = math.inf, unit: str = "", **kw: bool) -> Param:
    return Param(name, REAL32, value, lo, hi, unit, **kw)


def _int(name: str, value: int, lo: float, hi: float, **kw: bool) -> Param:
    return Param(name, INT32, value, lo, hi, **kw)


def build_params(
    vehicle: VehicleParams,
    attitude: AttitudeGains,
    rate: RateGains,
    commander: pm.CommanderParams,
    *,
    airmode: int = 0,
    yaw_torque_cutoff_hz: float = 0.0,
    ca_km: float | None = None,
    ca_ct: float | None = None,
    sysid: int = 1,
) -> ParamTable:
    """The table for one vehicle; ``rate`` are the gains the rate loop uses (already scaled)."""
    axes = ("ROLL", "PITCH", "YAW")
    out: list[Param] = []
    for j, ax in enumerate(axes):
        out.append(_real(f"MC_{ax}_P", attitude.p[j], 0.0, 12.0, "1/s"))
        out.append(_real(f"MC_{ax}RATE_MAX", math.degrees(attitude.rate_max[j]), 0.0, 1800.0, "deg/s"))
        out.append(_real(f"MC_{ax}RATE_P", rate.p[j], 0.0, 20.0))
        out.append(_real(f"MC_{ax}RATE_I", rate.i[j], 0.0, 20.0))
        out.append(_real(f"MC_{ax}RATE_D", rate.d[j], 0.0, 2.0))
        out.append(_real(f"MC_{ax}RATE_FF", rate.ff[j], 0.0, 20.0))
        out.append(_real(f"MC_{ax}RATE_K", rate.k[j], 0.01, 5.0))
    for j, short in enumerate(("RR", "PR", "YR")):
        out.append(_real(f"MC_{short}_INT_LIM", rate.int_lim[j], 0.0, 1.0))
    out += [
        _real("MC_YAW_WEIGHT", attitude.yaw_weight, 0.0, 1.0),
        _real("MC_YAW_TQ_CUTOFF", yaw_torque_cutoff_hz, 0.0, 10.0, "Hz"),
        _int("MC_AIRMODE", airmode, 0, 2),
        _real("COM_OF_LOSS_T", commander.offboard_loss_timeout, 0.0, 60.0, "s"),
        _int("COM_OBL_RC_ACT", _OBL_FROM_ACTION[commander.failsafe], 0, 7),
        _real("COM_DISARM_LAND", commander.disarm_land, -1.0, 20.0, "s"),
        _real("COM_DISARM_PRFLT", commander.disarm_preflight, -1.0, 20.0, "s"),
        _real("MIS_TAKEOFF_ALT", 2.5, 0.0, 1000.0, "m"),
        _real("MPC_THR_HOVER", vehicle.mass * vehicle.gravity / (vehicle.n_rotors * vehicle.u_max), 0.1, 0.8),
        _real("THR_MDL_FAC", vehicle.thrust_model_factor, 0.0, 1.0),
    ]
    out += [_real(name, v, lo, hi, unit) for name, (v, lo, hi, unit) in MPC_DEFAULTS.items()]
    # the vehicle: read-only in effect (a reboot on PX4)
    ro = {"vehicle": True}
    n = vehicle.n_rotors
    km = vehicle.kappa if ca_km is None else ca_km
    ct = vehicle.u_max if ca_ct is None else ca_ct
    out += [_int("CA_METHOD", 2, 0, 2, **ro), _int("CA_ROTOR_COUNT", n, 0, 12, **ro)]
    for i, ((x, y), spin) in enumerate(zip(vehicle.positions, vehicle.spin, strict=True)):
        frd = {"PX": x + 0.0, "PY": 0.0 - y, "PZ": 0.0, "AX": 0.0, "AY": 0.0, "AZ": -1.0, "KM": -spin * km, "CT": ct}
        out += [_real(f"CA_ROTOR{i}_{k}", v, -100.0, 100.0, **ro) for k, v in frd.items()]
    xs = [abs(p[0]) for p in vehicle.positions]
    ys = [abs(p[1]) for p in vehicle.positions]
    sp = vehicle.sim
    out += [
        _real("SIH_MASS", vehicle.mass, 0.0, 100.0, "kg", **ro),
        _real("SIH_IXX", vehicle.inertia[0], 0.0, 100.0, "kg m^2", **ro),
        _real("SIH_IYY", vehicle.inertia[1], 0.0, 100.0, "kg m^2", **ro),
        _real("SIH_IZZ", vehicle.inertia[2], 0.0, 100.0, "kg m^2", **ro),
        _real("SIH_L_ROLL", max(ys), 0.0, 100.0, "m", **ro),
        _real("SIH_L_PITCH", max(xs), 0.0, 100.0, "m", **ro),
        _real("SIH_T_MAX", vehicle.u_max, 0.0, 1000.0, "N", **ro),
        _real("SIH_Q_MAX", vehicle.kappa * vehicle.u_max, 0.0, 100.0, "N m", **ro),
        _real("SIH_T_TAU", vehicle.time_constant, 0.0, 10.0, "s", **ro),
        _real("SIH_KDV", sp.linear_drag, 0.0, 100.0, "N/(m/s)", **ro),
        _real("SIH_KDW", sp.angular_damping, 0.0, 100.0, "N m/(rad/s)", **ro),
        _int("MAV_SYS_ID", sysid, 1, 250, **ro),
    ]
    return ParamTable(out)
