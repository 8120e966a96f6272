"""Back onto the mission after the bridge lost control of the vehicle (a link blackout with ``--reconnect``).

While the link was down the autopilot's failsafe flew the vehicle somewhere else (PX4: hold, return or land).
When the bridge has it again, jumping straight to the mission's reference would be a step of up to metres;
``Reentry`` instead starts the reference where the vehicle is, at rest, and blends it into the mission's own
reference over ``duration`` seconds of mission time with a quintic (zero rate and acceleration at both ends):

    r(t) = p0 + s(τ) (p_m(t) - p0),  τ = (t - t0) / T,
    v = s'(τ)/T (p_m - p0) + s v_m,  a = s''(τ)/T² (p_m - p0) + 2 s'(τ)/T v_m + s a_m

and likewise for yaw (the shorter way round). Attitude-level references (a flip's q_d) are left out while
blending. ``duration_for`` picks T from the distance: at least ``MIN_DURATION``, at most ``SPEED`` m/s on average.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tiltlink.control.quat import Vec3
from tiltlink.control.reference import Reference

__all__ = ["MIN_DURATION", "SPEED", "Reentry"]

MIN_DURATION = 1.5  # [s]
SPEED = 1.0  # [m/s] mean speed of the way back at most


def _quintic(s: float) -> tuple[float, float, float]:
    s = min(max(s, 0.0), 1.0)
    value = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
    return value, 30.0 * s * s * (1.0 - s) ** 2, 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)


@dataclass(frozen=True)
class Reentry:
    """From ``p0`` [m] and ``yaw0`` [rad] (where the vehicle was at mission time ``t0`` [s]) into the mission's
    reference by ``t0 + duration``."""

    p0: Vec3
    yaw0: float
    t0: float
    duration: float

    @staticmethod
    def duration_for(p0: Vec3, target: Vec3) -> float:
        d = math.dist(p0, target)
        return max(MIN_DURATION, d / SPEED)

    def done(self, t: float) -> bool:
        return t >= self.t0 + self.duration

    def blend(self, t: float, ref: Reference) -> Reference:
        """The reference at mission time ``t`` given the mission's own ``ref`` for that time."""
        T = self.duration
        if t >= self.t0 + T:
            return ref
        s, ds, dds = _quintic((t - self.t0) / T)
        ds, dds = ds / T, dds / (T * T)
        p0, pm, vm, am = self.p0, ref.p, ref.v, ref.a
        d = (pm[0] - p0[0], pm[1] - p0[1], pm[2] - p0[2])
        e = math.remainder(ref.yaw - self.yaw0, 2.0 * math.pi)
        return Reference(
            (p0[0] + s * d[0], p0[1] + s * d[1], p0[2] + s * d[2]),
            (ds * d[0] + s * vm[0], ds * d[1] + s * vm[1], ds * d[2] + s * vm[2]),
            tuple(dds * d[i] + 2.0 * ds * vm[i] + s * am[i] for i in range(3)),  # type: ignore[arg-type]
            self.yaw0 + s * e,
            ds * e + s * ref.yaw_rate,
        )
