"""One control step, the cascade of Fig. 1: reference -> position loop -> attitude law -> allocation.

:meth:`Controller.step` is pure: the same state, reference and integrator state give the same output, bit for
bit (``tiltlink replay`` relies on it). With ``ControllerOptions(position_integral=True)`` (beyond the paper:
:mod:`tiltlink.control.position_integral`) the position loop's integrator state goes in as ``integral`` and
comes back in ``ControlOutput.integral``, for the caller to pass into the next step; off (the default, the
paper's PD loop) it is ``None`` and the step is the paper's cascade unchanged. Everything is in the paper's
frames (inertial z up, body z along the thrust).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from tiltlink.control.allocation import ALLOCATORS, make_allocator
from tiltlink.control.attitude_error import reduced_angle, yaw_angle
from tiltlink.control.config import VehicleConfig
from tiltlink.control.laws import conventional_terms, rate_setpoint, tilt_prioritized_terms
from tiltlink.control.position import collective_thrust, commanded_acceleration, desired_attitude
from tiltlink.control.position_integral import PositionIntegral, update_integral
from tiltlink.control.quat import Quat, Vec3
from tiltlink.control.reference import Reference

__all__ = ["ControlOutput", "Controller", "ControllerOptions", "PositionIntegral", "Reference", "VehicleState"]

LAWS = ("tilt", "conventional")


@dataclass(frozen=True)
class ControllerOptions:
    law: str = "tilt"  # "tilt": eq. (21); "conventional": eq. (35)
    allocation: str = "prioritized"  # "prioritized" (41)-(47), "clip", or "px4" (sequential desaturation)
    airmode: int = 0  # MC_AIRMODE for allocation = "px4"
    exact_decoupling: bool = False  # paper-notes errata 3 and 5 (default: the printed law)
    yaw_torque_zero: bool = False  # force τz = 0 before allocation (Fig. 5)
    saturation: bool = True  # False: no rotor limits at all, u = B⁻¹ v (Fig. 4/5 as in the paper)
    position_integral: bool = False  # integral action in (48), beyond the paper (on for flights, off for Fig. 4-12)

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ValueError(f"unknown law {self.law!r}: choose one of {', '.join(LAWS)}")
        if self.allocation not in ALLOCATORS:
            raise ValueError(f"unknown allocation {self.allocation!r}: choose one of {', '.join(ALLOCATORS)}")


class VehicleState(NamedTuple):
    t: float  # [s]
    p: Vec3  # [m] inertial, z up
    v: Vec3  # [m/s]
    q: Quat  # attitude, eq. (1)
    w: Vec3  # [rad/s] body


class ControlOutput(NamedTuple):
    f_des: float  # [N] desired collective thrust (before allocation)
    tau_des: Vec3  # [N m] desired torque
    f: float  # [N] applied collective thrust after allocation
    tau: Vec3  # [N m] applied torque
    u: tuple[float, ...]  # [N] rotor thrusts, config rotor order
    tilt_limited: bool
    thrust_limited: bool
    yaw_limited: bool
    q_d: Quat
    w_d: Vec3  # [rad/s] in B_d
    dw_d: Vec3  # [rad/s²] in B_d
    red_err: float  # [rad] reduced-attitude error angle
    yaw_err: float  # [rad] yaw error angle
    rates_sp: Vec3  # [rad/s] body: the rate set point that reproduces the law through a K_d rate loop
    integral: PositionIntegral | None = None  # the position integrator after this step (None: integral off)


class Controller:
    """Position loop (48)-(52), the chosen attitude law, and the chosen allocation, for one vehicle config."""

    __slots__ = ("allocate", "config", "drag", "gains", "horizon", "inertia", "law", "options", "pos")

    def __init__(self, config: VehicleConfig, options: ControllerOptions | None = None) -> None:
        self.config = config
        self.options = options or ControllerOptions()
        self.gains = config.attitude
        self.inertia = config.inertia
        self.pos = pg = config.position
        h_xy, h_z = pg.sigma_xy / pg.zeta_xy, pg.sigma_z / pg.zeta_z
        self.horizon = (h_xy, h_xy, h_z)  # [s] (48)'s envelope time constants, the integral's look-ahead
        self.drag = pg.linear_drag / config.mass  # [1/s] c/m, the drag feed-forward (beyond the paper; 0: off)
        self.law = tilt_prioritized_terms if self.options.law == "tilt" else conventional_terms
        self.allocate = make_allocator(config.geometry, self.options.allocation, self.options.airmode)

    def step(self, state: VehicleState, ref: Reference, integral: PositionIntegral | None = None) -> ControlOutput:
        """One cycle. ``integral``: the previous step's ``ControlOutput.integral`` (None: a fresh integrator);
        ignored unless ``options.position_integral``."""
        cfg = self.config
        q, w = state.q, state.w
        integ = None
        if self.options.position_integral:
            integ = integral if integral is not None else PositionIntegral()
        if ref.q_d is None:
            pg = self.pos
            p_d, v = ref.p, state.v
            if integ is not None:
                integ = update_integral(integ, pg.integral, self.horizon, state.t, state.p, v, p_d, ref.v, ref.a)
                i, b = integ.i, integ.bias
                p_d = (p_d[0] + i[0], p_d[1] + i[1], p_d[2] + i[2])  # the integral as a set-point shift
                v = (v[0] - b[0], v[1] - b[1], v[2] - b[2])  # the velocity estimate less its estimated bias
            acc = commanded_acceleration(
                state.p, v, p_d, ref.v, ref.a, pg.sigma_xy, pg.zeta_xy, pg.sigma_z, pg.zeta_z, self.drag
            )  # (48), plus the drag feed-forward on a vehicle with [position] linear_drag
            q_d = desired_attitude(acc, ref.yaw, cfg.gravity)  # (50)-(52)
            w_d: Vec3 = (0.0, 0.0, ref.yaw_rate)
            dw_d: Vec3 = (0.0, 0.0, 0.0)
            f = collective_thrust(q, acc, cfg.mass, cfg.gravity)  # (49)
        else:
            q_d, w_d, dw_d = ref.q_d, ref.w_d, ref.dw_d
            if integ is not None:  # attitude-level reference: the integrator holds, re-anchored at this state
                integ = PositionIntegral(integ.i, integ.bias, integ.rate, state.p, state.t)
            if ref.f is None:
                pg = self.pos
                az = ref.a[2] + 2.0 * pg.zeta_z / pg.sigma_z * (ref.v[2] - state.v[2])
                az += (ref.p[2] - state.p[2]) / (pg.sigma_z * pg.sigma_z) + self.drag * state.v[2]
                f = collective_thrust(q, (0.0, 0.0, az), cfg.mass, cfg.gravity)
            else:
                f = ref.f
        res = self.law(q, w, q_d, w_d, dw_d, self.gains, self.inertia, self.options.exact_decoupling)
        tx, ty, tz = res.tau
        if self.options.yaw_torque_zero:
            tz = 0.0
        if self.options.saturation:
            a = self.allocate(f, tx, ty, tz)
            f_hat, tau_hat, u = a.f, a.tau, a.u
            flags = (a.tilt_limited, a.thrust_limited, a.yaw_limited)
        else:
            f_hat, tau_hat = f, (tx, ty, tz)
            u = cfg.geometry.unmix((f, tx, ty, tz))
            flags = (False, False, False)
        q_e = res.q_e
        return ControlOutput(
            f,
            (tx, ty, tz),
            f_hat,
            tau_hat,
            u,
            flags[0],
            flags[1],
            flags[2],
            q_d,
            w_d,
            dw_d,
            reduced_angle(q_e),
            yaw_angle(q_e),
            rate_setpoint(res, w, self.gains),
            integ,
        )


def output_is_finite(out: ControlOutput) -> bool:
    """True when every number a link reads from a ControlOutput (thrusts, torques, rotor thrusts, rate set
    point) is finite."""
    isfinite = math.isfinite
    if not (isfinite(out.f) and isfinite(out.f_des)):
        return False
    for seq in (out.tau, out.u, out.rates_sp):
        for x in seq:
            if not isfinite(x):
                return False
    return True


def is_valid_state(state: VehicleState) -> bool:
    """Finite everywhere and a unit attitude quaternion (|q| within 1e-3): the bridge's telemetry check."""
    vals = (*state.p, *state.v, *state.q, *state.w, state.t)
    if not all(math.isfinite(x) for x in vals):
        return False
    q = state.q
    return abs(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - 1.0) < 2e-3
