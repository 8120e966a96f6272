"""References: what the vehicle should do at time t, as pure functions of time.

A :class:`Reference` is position-level (p, v, a, yaw, yaw rate: the position loop (48)-(52) turns it into an
attitude reference) or, when ``q_d`` is set, attitude-level (q_d, ω_d, ω̇_d in B_d and the collective thrust f; a
``None`` f means "hold altitude with (49)").

Scenarios (``make_scenario``): ``hover``; ``step`` (Sec. VI-B1: 2 m x step and a 0 -> 135° yaw step);
``reorient`` (the Fig. 4 initial attitude error, applied as an attitude step while hovering, then position hold);
``flip`` (Sec. VI-B2, a six-phase flip after Lupashin et al. [38], see :class:`Flip`); or a CSV trajectory file
(columns t, x, y, z, yaw; linear interpolation, yaw in degrees). A :class:`Mission` wraps a scenario for a
real flight: take off from the ground, fly the scenario, land.

For set-point references ω_d = (0, 0, yaw rate) and ω̇_d = 0 (paper-notes: the nominal manoeuvre is hover).
"""

from __future__ import annotations

import bisect
import csv
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from tiltlink.control import quat
from tiltlink.control.quat import Quat, Vec3

ZERO: Vec3 = (0.0, 0.0, 0.0)
FIG4_ERROR: Quat = quat.normalize((0.37, 0.31, -0.39, 0.78))  # Fig. 4 initial attitude error q_e


class Reference(NamedTuple):
    p: Vec3  # [m] desired position, inertial (z up)
    v: Vec3 = ZERO  # [m/s]
    a: Vec3 = ZERO  # [m/s²] feed-forward acceleration
    yaw: float = 0.0  # [rad] desired yaw about the thrust axis, (52)
    yaw_rate: float = 0.0  # [rad/s]
    q_d: Quat | None = None  # attitude-level override
    w_d: Vec3 = ZERO  # [rad/s] in B_d (attitude-level only)
    dw_d: Vec3 = ZERO  # [rad/s²] in B_d (attitude-level only)
    f: float | None = None  # [N] collective thrust (attitude-level only); None: hold altitude via (49)


class Scenario:
    """A named reference over ``[0, duration]`` that starts hovering at ``start`` (position, yaw)."""

    name: str = "scenario"
    duration: float = 5.0
    start: tuple[Vec3, float] = ((0.0, 0.0, 1.0), 0.0)

    def reference(self, t: float) -> Reference:
        raise NotImplementedError


@dataclass(frozen=True)
class Hover(Scenario):
    position: Vec3 = (0.0, 0.0, 1.0)
    yaw: float = 0.0
    duration: float = 5.0
    name: str = "hover"

    @property
    def start(self) -> tuple[Vec3, float]:  # type: ignore[override]
        return self.position, self.yaw

    def reference(self, t: float) -> Reference:
        return Reference(self.position, yaw=self.yaw)


@dataclass(frozen=True)
class Step(Scenario):
    """Sec. VI-B1: from hover at ``origin``, a set-point step of ``dx`` [m] along x and yaw 0 -> ``yaw_deg``."""

    origin: Vec3 = (0.0, 0.0, 1.5)
    dx: float = 2.0
    yaw_deg: float = 135.0
    duration: float = 6.0
    name: str = "step"

    @property
    def start(self) -> tuple[Vec3, float]:  # type: ignore[override]
        return self.origin, 0.0

    def reference(self, t: float) -> Reference:
        if t < 0.0:
            return Reference(self.origin)
        o = self.origin
        return Reference((o[0] + self.dx, o[1], o[2]), yaw=math.radians(self.yaw_deg))


@dataclass(frozen=True)
class Reorient(Scenario):
    """The Fig. 4 error while hovering: for ``hold`` seconds track q_d = q_e0 ⊗ q_level (altitude held via (49)),
    then return to position hold at ``origin``."""

    origin: Vec3 = (0.0, 0.0, 3.0)
    error: Quat = FIG4_ERROR
    hold: float = 0.6
    duration: float = 5.0
    name: str = "reorient"

    @property
    def start(self) -> tuple[Vec3, float]:  # type: ignore[override]
        return self.origin, 0.0

    def reference(self, t: float) -> Reference:
        if 0.0 <= t < self.hold:
            return Reference(self.origin, q_d=quat.mul(self.error, quat.IDENTITY))
        return Reference(self.origin)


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
        s, ds, dds = _smooth((t - t_a) / span)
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


@dataclass(frozen=True)
class Trajectory(Scenario):
    """A time-stamped trajectory from a CSV file (header ``t,x,y,z,yaw``; s, m, m, m, degrees); linear
    interpolation, held at the ends. Velocities are the segment slopes."""

    t: tuple[float, ...] = ()
    points: tuple[tuple[float, float, float, float], ...] = ()
    name: str = "trajectory"

    @classmethod
    def from_csv(cls, path: str | Path) -> Trajectory:
        p = Path(path)
        try:
            with p.open(newline="", encoding="utf-8") as fh:
                reader = csv.DictReader(fh)
                missing = {"t", "x", "y", "z", "yaw"} - set(reader.fieldnames or ())
                if missing:
                    raise ValueError(f"{p}: missing column(s) {', '.join(sorted(missing))} (need t,x,y,z,yaw)")
                ts: list[float] = []
                pts: list[tuple[float, float, float, float]] = []
                for line, row in enumerate(reader, start=2):
                    try:
                        vals = [float(row[k]) for k in ("t", "x", "y", "z", "yaw")]
                    except (TypeError, ValueError):
                        raise ValueError(f"{p}:{line}: not a number in {row}") from None
                    if not all(math.isfinite(x) for x in vals):
                        raise ValueError(f"{p}:{line}: non-finite value in {row}")
                    if ts and vals[0] <= ts[-1]:
                        raise ValueError(f"{p}:{line}: time must increase (t={vals[0]} after {ts[-1]})")
                    ts.append(vals[0])
                    pts.append((vals[1], vals[2], vals[3], math.radians(vals[4])))
        except OSError as exc:
            raise ValueError(f"{p}: cannot read trajectory: {exc.strerror or exc}") from None
        if len(ts) < 1:
            raise ValueError(f"{p}: no trajectory points")
        return cls(tuple(ts), tuple(pts), name=p.stem)

    @property
    def duration(self) -> float:  # type: ignore[override]
        return self.t[-1] - self.t[0] if self.t else 0.0

    @property
    def start(self) -> tuple[Vec3, float]:  # type: ignore[override]
        x, y, z, yaw = self.points[0]
        return (x, y, z), yaw

    def reference(self, t: float) -> Reference:
        tt = t + self.t[0]
        i = bisect.bisect_right(self.t, tt) - 1
        if i < 0:
            x, y, z, yaw = self.points[0]
            return Reference((x, y, z), yaw=yaw)
        if i >= len(self.t) - 1:
            x, y, z, yaw = self.points[-1]
            return Reference((x, y, z), yaw=yaw)
        t0, t1 = self.t[i], self.t[i + 1]
        a, b = self.points[i], self.points[i + 1]
        s = (tt - t0) / (t1 - t0)
        v = tuple((b[k] - a[k]) / (t1 - t0) for k in range(4))
        pos = tuple(a[k] + s * (b[k] - a[k]) for k in range(4))
        return Reference((pos[0], pos[1], pos[2]), (v[0], v[1], v[2]), yaw=pos[3], yaw_rate=v[3])


SCENARIOS = ("hover", "step", "flip", "reorient")


def make_scenario(name: str, **options: float) -> Scenario:
    """The scenario ``name`` (one of :data:`SCENARIOS`, or a path to a ``.csv`` trajectory) with options."""
    kinds: dict[str, type[Scenario]] = {"hover": Hover, "step": Step, "flip": Flip, "reorient": Reorient}
    if name in kinds:
        known = sorted(  # the numeric parameters (what --scenario-option can set)
            f.name
            for f in dataclasses.fields(kinds[name])  # type: ignore[arg-type]
            if isinstance(f.default, int | float) and not isinstance(f.default, bool)
        )
        unknown = sorted(set(options) - set(known))
        if unknown:
            raise ValueError(
                f"scenario {name}: unknown option{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} "
                f"(known: {', '.join(known) or 'none'})"
            )
        try:
            return kinds[name](**options)  # type: ignore[call-arg]
        except TypeError as exc:
            raise ValueError(f"scenario {name}: {exc}") from None
    if name.endswith(".csv"):
        return Trajectory.from_csv(name)
    raise ValueError(f"unknown scenario {name!r}: choose one of {', '.join(SCENARIOS)} or a .csv trajectory file")


def _smooth(s: float) -> tuple[float, float, float]:
    """Quintic 0 -> 1 on s in [0, 1]: value, first and second derivative (zero rate and acceleration at ends)."""
    s = min(max(s, 0.0), 1.0)
    return (
        s * s * s * (10.0 - 15.0 * s + 6.0 * s * s),
        30.0 * s * s * (1.0 - s) ** 2,
        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s),
    )


@dataclass(frozen=True)
class Mission:
    """Take off from ``ground`` to the scenario's start, settle, fly the scenario, return and land.

    Times: ``takeoff`` s climbing (quintic), ``settle`` s hovering, the scenario, ``settle`` s, ``land`` s
    descending back to ``ground`` (quintic, ending 5 cm below so that the vehicle sits on the ground).
    """

    scenario: Scenario
    ground: Vec3 = (0.0, 0.0, 0.0)
    takeoff: float = 2.0
    settle: float = 1.0
    land: float = 2.0

    @property
    def t_scenario(self) -> float:
        return self.takeoff + self.settle

    @property
    def duration(self) -> float:
        return self.t_scenario + self.scenario.duration + self.settle + self.land

    def phase(self, t: float) -> str:
        if t < self.takeoff:
            return "takeoff"
        if t < self.t_scenario:
            return "settle"
        if t < self.t_scenario + self.scenario.duration:
            return "scenario"
        if t < self.duration - self.land:
            return "return"
        if t < self.duration:
            return "land"
        return "done"

    def _between(self, a: Vec3, b: Vec3, t: float, T: float, yaw: float) -> Reference:
        s, ds, dds = _smooth(t / T)
        d = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        return Reference(
            (a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]),
            (ds * d[0] / T, ds * d[1] / T, ds * d[2] / T),
            (dds * d[0] / T**2, dds * d[1] / T**2, dds * d[2] / T**2),
            yaw,
        )

    def reference(self, t: float) -> Reference:
        start, yaw0 = self.scenario.start
        g = self.ground
        above = (g[0] + start[0], g[1] + start[1], g[2] + start[2])
        if t < self.takeoff:
            return self._between((above[0], above[1], g[2]), above, t, self.takeoff, yaw0)
        if t < self.t_scenario:
            return Reference(above, yaw=yaw0)
        ts = t - self.t_scenario
        if ts < self.scenario.duration:
            r = self.scenario.reference(ts)
            return r._replace(p=(r.p[0] + g[0], r.p[1] + g[1], r.p[2] + g[2]))
        end = self.scenario.reference(self.scenario.duration)
        end_p = (end.p[0] + g[0], end.p[1] + g[1], end.p[2] + g[2])
        tl = t - (self.duration - self.land)
        if tl < 0.0:
            return Reference(end_p, yaw=end.yaw)
        touch = (end_p[0], end_p[1], g[2] - 0.05)
        return self._between(end_p, touch, min(tl, self.land), self.land, end.yaw)


@dataclass(frozen=True)
class Landing:
    """The interrupted flight's way down: hold x, y and yaw where the vehicle is, descend at ``speed`` [m/s] from
    ``p`` (at mission time ``t0`` [s]) to 10 cm below ``ground`` [m] (so that the vehicle sits on it)."""

    p: Vec3
    yaw: float
    t0: float
    speed: float
    ground: float

    def reference(self, t: float) -> Reference:
        z = max(self.ground - 0.1, self.p[2] - self.speed * (t - self.t0))
        vz = -self.speed if z > self.ground - 0.1 else 0.0
        return Reference((self.p[0], self.p[1], z), (0.0, 0.0, vz), ZERO, self.yaw, 0.0)
