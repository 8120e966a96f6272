"""A real flight around a scenario: :class:`Mission` (take off, settle, fly the scenario, return, land) and
:class:`Landing` (the interrupted flight's way down from where the vehicle is). Pure functions of time."""

from __future__ import annotations

from dataclasses import dataclass, field

from tiltlink.control.quat import Vec3
from tiltlink.control.reference import ZERO, Reference, Scenario, quintic


@dataclass(frozen=True)
class Mission:
    """Take off from ``ground`` to the scenario's start, settle, fly the scenario, return and land.

    Times: ``takeoff`` s climbing (quintic), ``settle`` s hovering, the scenario, ``settle`` s, ``land`` s
    descending back to ``ground`` (quintic, ending 5 cm below so that the vehicle sits on the ground). The phase
    boundaries are computed once (``phase`` and ``reference`` run every control cycle).
    """

    scenario: Scenario
    ground: Vec3 = (0.0, 0.0, 0.0)
    takeoff: float = 2.0
    settle: float = 1.0
    land: float = 2.0
    #: [s] the ends of settle, scenario, return and land (the mission's duration)
    _ends: tuple[float, float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t_scenario = self.takeoff + self.settle
        duration = t_scenario + self.scenario.duration + self.settle + self.land
        ends = (t_scenario, t_scenario + self.scenario.duration, duration - self.land, duration)
        object.__setattr__(self, "_ends", ends)

    @property
    def t_scenario(self) -> float:
        return self._ends[0]

    @property
    def duration(self) -> float:
        return self._ends[3]

    def phase(self, t: float) -> str:
        if t < self.takeoff:
            return "takeoff"
        settled, scenario_end, returned, duration = self._ends
        if t < settled:
            return "settle"
        if t < scenario_end:
            return "scenario"
        if t < returned:
            return "return"
        if t < duration:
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
        scenario = self.scenario
        start, yaw0 = scenario.start
        g = self.ground
        above = (g[0] + start[0], g[1] + start[1], g[2] + start[2])
        if t < self.takeoff:
            return self._between((above[0], above[1], g[2]), above, t, self.takeoff, yaw0)
        settled, _, returned, _ = self._ends
        if t < settled:
            return Reference(above, yaw=yaw0)
        ts = t - settled
        if ts < scenario.duration:
            r = scenario.reference(ts)
            p = r.p
            return Reference((p[0] + g[0], p[1] + g[1], p[2] + g[2]), *r[1:])  # r with p shifted (no _replace)
        end = scenario.reference(scenario.duration)
        end_p = (end.p[0] + g[0], end.p[1] + g[1], end.p[2] + g[2])
        tl = t - returned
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
