"""A real flight around a scenario: :class:`Mission` (take off, settle, fly the scenario, return, land) and
:class:`Landing` (the interrupted flight's way down from where the vehicle is). Pure functions of time."""

from __future__ import annotations

from dataclasses import dataclass

from tiltlink.control.quat import Vec3
from tiltlink.control.reference import ZERO, Reference, Scenario, quintic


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
        s, ds, dds = quintic(t / T)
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
