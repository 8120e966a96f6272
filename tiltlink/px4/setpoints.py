"""PX4's set-point conventions, the normalizations every link shares: rotor thrust -> motor command through the
thrust curve (THR_MDL_FAC), body rates + thrust for PX4's rate loop, and torque + thrust in the units of PX4's
control allocator. Each is the exact inverse of what the receiving side applies."""

from __future__ import annotations

import math
from collections.abc import Sequence

from tiltlink.px4.units import AllocatorUnits
from tiltlink.wire.frames import Quat, Vec3, body_flu_to_frd, quat_nwu_flu_to_ned_frd

HOLD_THRUST_BAND = 0.15
"""The level hold's thrust stays within +-15 % of hover: the last thrust keeps what the position loop's integral
learned about the vehicle's real weight, the band keeps a climb or a brake in progress from being held."""


def clamp(x: float, lo: float, hi: float) -> float:
    """x clamped to [lo, hi]; NaN -> lo."""
    if x >= lo:
        return x if x <= hi else hi
    return lo  # also NaN


def motor_command(u: float, u_max: float, thrust_model_factor: float) -> float:
    """Normalized motor command c in [0, 1] for rotor thrust u [N] (inverse of ``motor_thrust``)."""
    rel = clamp(u / u_max, 0.0, 1.0)
    f = thrust_model_factor
    if f <= 0.0 or rel <= 0.0:
        return rel
    b = 1.0 - f
    # the root of f c^2 + b c - rel = 0 in the form without cancellation for small f
    return clamp(2.0 * rel / (b + math.sqrt(b * b + 4.0 * f * rel)), 0.0, 1.0)


def motor_thrust(c: float, u_min: float, u_max: float, thrust_model_factor: float) -> float:
    """Rotor thrust [N] a simulator produces from command c: rel = f c^2 + (1 - f) c, T = rel u_max clamped.

    c <= 0 or NaN means the rotor is stopped (0 N). Used by tests for the round trip.
    """
    if not c > 0.0:
        return 0.0
    f = thrust_model_factor
    rel = f * c * c + (1.0 - f) * c
    return clamp(rel * u_max, u_min, u_max)


def rates_thrust(
    rates_sp: Sequence[float], f: float, n_rotors: int, u_max: float, max_rate: float
) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw rate FRD [rad/s], normalized thrust [0, 1]) for SET_ATTITUDE_TARGET."""
    p, q, r = body_flu_to_frd((rates_sp[0], rates_sp[1], rates_sp[2]))
    return (
        clamp(p, -max_rate, max_rate),
        clamp(q, -max_rate, max_rate),
        clamp(r, -max_rate, max_rate),
        clamp(f / (n_rotors * u_max), 0.0, 1.0),
    )


def torque_thrust_setpoint(f: float, tau_flu: Vec3, units: AllocatorUnits) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw in [-1, 1], thrust in [0, 1]) normalized for PX4's allocator, from collective thrust f [N]
    and body torque FLU [N m]. The thrust set point's z is minus the returned thrust (z down in FRD)."""
    tx, ty, tz = body_flu_to_frd(tau_flu)
    return (
        clamp(tx / units.roll, -1.0, 1.0),
        clamp(ty / units.pitch, -1.0, 1.0),
        clamp(tz / units.yaw, -1.0, 1.0),
        clamp(f / units.thrust, 0.0, 1.0),
    )


def level_hold(q: Quat, thrust: float, hover: float) -> tuple[float, ...]:
    """The rates-mode hold: (0, 0, 0, thrust, qw, qx, qy, qz) with a level attitude at the heading of ``q``.

    ``q``: the last known attitude (w, x, y, z), body FLU -> earth NWU; ``thrust``: the last normalized thrust,
    clamped to ``hover`` (normalized hover thrust) +- ``HOLD_THRUST_BAND``; NaN -> hover. The attitude comes
    back body FRD -> earth NED, PX4's frames, for SET_ATTITUDE_TARGET with its body rates ignored: PX4's own
    attitude loop then levels the vehicle and keeps it level, where a held body-rate set point keeps it turning
    (or tilted) until the offboard-loss failsafe. The zero rates are what a link that cannot send an attitude
    sends instead. A ``q`` that is not finite or not of unit size holds heading north.
    """
    w, x, y, z = q
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    if not math.isfinite(yaw) or not abs(w * w + x * x + y * y + z * z - 1.0) < 0.1:
        yaw = 0.0
    level = quat_nwu_flu_to_ned_frd((math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)))
    lo, hi = hover * (1.0 - HOLD_THRUST_BAND), hover * (1.0 + HOLD_THRUST_BAND)
    held = clamp(thrust, lo, hi) if math.isfinite(thrust) else hover
    return (0.0, 0.0, 0.0, clamp(held, 0.0, 1.0), *level)


__all__ = [
    "HOLD_THRUST_BAND",
    "clamp",
    "level_hold",
    "motor_command",
    "motor_thrust",
    "rates_thrust",
    "torque_thrust_setpoint",
]
