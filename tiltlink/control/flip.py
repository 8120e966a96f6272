"""The flip of Sec. VI-B2 (after Lupashin et al. [38]): :class:`Flip`, a pure function of time."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from tiltlink.control import quat
from tiltlink.control.quat import Vec3
from tiltlink.control.reference import Reference, Scenario, quintic


@dataclass(frozen=True)
class Flip(Scenario):
    """A flip about the inertial y axis with an optional yaw rotation about the thrust axis, after [38].

    Phases (times from the scenario start): hover until ``t0``; accelerate upwards for ``t_up`` at
    ``a_up`` [m/s²]; rotate by 2π in ``t_rot`` with a bang-bang angular acceleration (±8π/t_rot²) at constant
    thrust ``f_rot`` [N]; then level, and stop the remaining vertical velocity in ``t_brake``; then hover. The
    default times put the rotation at 0.37 s after the climb starts, as Fig. 9's snapshots suggest.

    The yaw about the thrust axis goes 0 -> ``yaw_deg`` along a quintic (zero rate and acceleration at both
    ends) over ``[yaw_t0, yaw_t1]`` (defaults: from the scenario start to the end of braking; ``None`` for
    yaw_t0 means ``t0``), so that the yaw rate during the rotation stays moderate: the gyroscopic term
    2 J_xx θ̇ ψ̇ of the nominal roll/pitch torque is what makes a fast yaw during the flip infeasible for the
    Table I vehicle. With the defaults (t_rot = 0.48 s, f_rot = 6.8 N) the nominal rotor thrusts of the flip with
    the 180° yaw stay within [u_min, u_max] with a margin of about 0.04 N (0.24 .. 3.07 N: feasible, near the
    limits); without the yaw they peak at 2.44 N (72 % of u_max). A faster rotation, or the yaw confined to
    [t0, end of braking], makes the nominal roll/pitch torque exceed (41).

    Position-level with the nominal acceleration as feed-forward (and the yaw profile) except during the
    rotation, which is attitude-level with the nominal q_d, ω_d, ω̇_d and f. The nominal position (for the
    error metrics) is integrated at construction.
    """

    origin: Vec3 = (0.0, 0.0, 2.0)
    mass: float = 0.523
    gravity: float = 9.81
    t0: float = 0.5
    t_up: float = 0.37
    a_up: float = 11.0
    t_rot: float = 0.48
    f_rot: float = 6.8
    yaw_deg: float = 180.0
    t_brake: float = 0.5
    yaw_t0: float | None = 0.0
    yaw_t1: float | None = None
    duration: float = 3.0
    name: str = "flip"
    _table: tuple[tuple[float, ...], ...] = field(init=False, repr=False, compare=False)

    @property
    def start(self) -> tuple[Vec3, float]:  # type: ignore[override]
        return self.origin, 0.0

    def __post_init__(self) -> None:
        # integrate the nominal vertical/forward motion on a fine grid (1 ms), semi-analytic per phase
        dt = 1e-3
        n = math.ceil(self.duration / dt) + 1
        x = z = vx = vz = 0.0
        rows = []
        for i in range(n):
            t = i * dt
            _, _, f, theta = self._attitude_profile(t, vz)
            ax = f * math.sin(theta) / self.mass
            az = f * math.cos(theta) / self.mass - self.gravity
            rows.append((t, x, z, vx, vz, ax, az))
            x += vx * dt + 0.5 * ax * dt * dt
            z += vz * dt + 0.5 * az * dt * dt
            vx += ax * dt
            vz += az * dt
        object.__setattr__(self, "_table", tuple(rows))

    def _phase_times(self) -> tuple[float, float, float]:
        a = self.t0 + self.t_up
        return a, a + self.t_rot, a + self.t_rot + self.t_brake

    def _attitude_profile(self, t: float, vz: float) -> tuple[float, float, float, float]:
        """(θ̇, θ̈, f, θ) of the nominal manoeuvre; during braking f depends on the nominal vz."""
        t_rot_start, t_rot_end, t_brake_end = self._phase_times()
        m, g = self.mass, self.gravity
        if t < self.t0:
            return 0.0, 0.0, m * g, 0.0
        if t < t_rot_start:
            return 0.0, 0.0, m * (g + self.a_up), 0.0
        if t < t_rot_end:
            s = t - t_rot_start
            alpha = 8.0 * math.pi / self.t_rot**2
            half = 0.5 * self.t_rot
            if s < half:
                return alpha * s, alpha, self.f_rot, 0.5 * alpha * s * s
            r = self.t_rot - s
            return alpha * r, -alpha, self.f_rot, 2.0 * math.pi - 0.5 * alpha * r * r
        if t < t_brake_end:
            return 0.0, 0.0, max(0.0, m * (g - vz / max(t_brake_end - t, 1e-3))), 0.0
        return 0.0, 0.0, m * g, 0.0

    def yaw_profile(self, t: float) -> tuple[float, float, float]:
        """Nominal yaw about the thrust axis: (ψ [rad], ψ̇ [rad/s], ψ̈ [rad/s²]) at time t."""
        t_a = self.t0 if self.yaw_t0 is None else self.yaw_t0
        t_b = self._phase_times()[2] if self.yaw_t1 is None else self.yaw_t1
        span = max(t_b - t_a, 1e-9)
        s, ds, dds = quintic((t - t_a) / span)
        if t <= t_a or t >= t_b:
            ds = dds = 0.0
        yaw = math.radians(self.yaw_deg)
        return yaw * s, yaw * ds / span, yaw * dds / span**2

    def nominal(self, t: float) -> tuple[Vec3, Vec3, Vec3]:
        """Nominal (p, v, a) at time t [m, m/s, m/s²]."""
        rows = self._table
        i = min(max(round(t / 1e-3), 0), len(rows) - 1)
        _, x, z, vx, vz, ax, az = rows[i]
        o = self.origin
        return (o[0] + x, o[1], o[2] + z), (vx, 0.0, vz), (ax, 0.0, az)

    def reference(self, t: float) -> Reference:
        p, v, a = self.nominal(t)
        t_rot_start, t_rot_end, _ = self._phase_times()
        psi, psi_dot, psi_dd = self.yaw_profile(t)
        if t_rot_start <= t < t_rot_end:
            theta_dot, theta_dd, f, theta = self._attitude_profile(t, v[2])
            # q_d = R_y(θ) R_z(ψ) (Hamilton, body -> world): yaw about the thrust axis, then the flip
            q_d = quat.hamilton_mul(quat.from_axis_angle((0.0, 1.0, 0.0), theta), quat.from_yaw(psi))
            sp, cp = math.sin(psi), math.cos(psi)
            w_d = (theta_dot * sp, theta_dot * cp, psi_dot)  # body rates in B_d
            dw_d = (theta_dd * sp + theta_dot * psi_dot * cp, theta_dd * cp - theta_dot * psi_dot * sp, psi_dd)
            return Reference(p, v, a, psi, psi_dot, q_d, w_d, dw_d, f)
        return Reference(p, v, a, psi, psi_dot)
