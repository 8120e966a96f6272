"""The scenarios a flight or an experiment flies (``make_scenario``): ``hover``; ``step`` (Sec. VI-B1: 2 m x step
and a 0 -> 135° yaw step); ``reorient`` (the Fig. 4 initial attitude error, applied as an attitude step while
hovering, then position hold); ``flip`` (Sec. VI-B2, :class:`tiltlink.control.flip.Flip`); or a CSV trajectory file
(columns t, x, y, z, yaw; linear interpolation, yaw in degrees). Each is a pure function of time.
"""

from __future__ import annotations

import bisect
import csv
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from tiltlink.control import quat
from tiltlink.control.flip import Flip
from tiltlink.control.quat import Quat, Vec3
from tiltlink.control.reference import Reference, Scenario

FIG4_ERROR: Quat = quat.normalize((0.37, 0.31, -0.39, 0.78))  # Fig. 4 initial attitude error q_e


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
