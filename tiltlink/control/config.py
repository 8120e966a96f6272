"""Vehicle configuration: a TOML file loaded into a validated, frozen :class:`VehicleConfig`.

Tables: ``[vehicle]`` (mass, inertia, gravity), ``[rotors]`` (geometry, limits, κ), ``[attitude]`` (gains, or
time constants for (37)-(38)), ``[position]`` (time constants and damping ratios for (48)). ``[sim]`` belongs
to the built-in SITL and is not read here. Any error names the file and the key, in one line.

Every number is checked against its physical sanity limit, one rule per key (``LIMITS``; the SITL's own
parser, ``sitl/config.py``, has the same table and ``tests/test_twins.py`` holds the two equal):

================================  ==================  =========================================
key                               limit               unit
================================  ==================  =========================================
vehicle.mass                      (0, 1e4]            kg
vehicle.inertia (each)            (0, 1e6]            kg m²
vehicle.gravity                   (0, 100]            m/s²
rotors.arm_length                 [1e-3, 100]         m
rotors.positions (each x, y)      [-100, 100]         m (and each rotor >= 1 mm from the centre)
rotors.u_min                      [0, 1e5]            N (and below u_max)
rotors.u_max                      (0, 1e5]            N
rotors.kappa                      (0, 10]             N m / N
rotors.time_constant              [0, 10]             s
rotors.thrust_model_factor        [0, 1]              -
attitude.kp_xy, kp_z              (0, 1e4]            N m / rad
attitude.kd_xy, kd_z              (0, 1e4]            N m / (rad/s)
attitude/position.sigma_*         (0, 10]             s
attitude/position.zeta_*          (0, 10]             -
================================  ==================  =========================================

Beyond the table, tiltlink needs four rotors, a non-singular mixer and 4 u_max > m g.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from tiltlink.control.geometry import LAYOUTS, Geometry, plus_layout, x_layout
from tiltlink.control.laws import AttitudeGains
from tiltlink.control.quat import Vec3

__all__ = [
    "LIMITS",
    "AttitudeGains",
    "ConfigError",
    "Geometry",
    "Limit",
    "PositionGains",
    "VehicleConfig",
    "load_config",
    "parse_config",
]


class Limit(NamedTuple):
    """An allowed range: ``lo <= x <= hi``, or ``lo < x`` when ``lo_open``."""

    lo: float
    hi: float
    lo_open: bool
    unit: str

    def admits(self, x: float) -> bool:
        return (self.lo < x if self.lo_open else self.lo <= x) and x <= self.hi  # False for NaN

    def text(self) -> str:
        unit = "" if self.unit == "-" else f" {self.unit}"
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]{unit}"


_GAIN = Limit(0.0, 1e4, True, "N m/rad")
_DAMP = Limit(0.0, 1e4, True, "N m s/rad")
_SIGMA = Limit(0.0, 10.0, True, "s")
_ZETA = Limit(0.0, 10.0, True, "-")
#: the physical sanity limit of every number in a vehicle file (the module docstring's table)
LIMITS: dict[str, Limit] = {
    "vehicle.mass": Limit(0.0, 1e4, True, "kg"),
    "vehicle.inertia": Limit(0.0, 1e6, True, "kg m^2"),
    "vehicle.gravity": Limit(0.0, 100.0, True, "m/s^2"),
    "rotors.arm_length": Limit(1e-3, 100.0, False, "m"),
    "rotors.positions": Limit(-100.0, 100.0, False, "m"),
    "rotors.u_min": Limit(0.0, 1e5, False, "N"),
    "rotors.u_max": Limit(0.0, 1e5, True, "N"),
    "rotors.kappa": Limit(0.0, 10.0, True, "N m/N"),
    "rotors.time_constant": Limit(0.0, 10.0, False, "s"),
    "rotors.thrust_model_factor": Limit(0.0, 1.0, False, "-"),
    "attitude.kp_xy": _GAIN,
    "attitude.kd_xy": _DAMP,
    "attitude.kp_z": _GAIN,
    "attitude.kd_z": _DAMP,
    **{f"{t}.sigma_{a}": _SIGMA for t in ("attitude", "position") for a in ("xy", "z")},
    **{f"{t}.zeta_{a}": _ZETA for t in ("attitude", "position") for a in ("xy", "z")},
}
#: [m] the smallest distance of a rotor from the centre
MIN_ARM = 1e-3


class ConfigError(ValueError):
    """A vehicle config file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class PositionGains:
    """Second-order error shaping (48) per axis: time constants σ [s] and damping ratios ζ [-]."""

    sigma_xy: float
    zeta_xy: float
    sigma_z: float
    zeta_z: float


@dataclass(frozen=True)
class VehicleConfig:
    name: str
    mass: float  # [kg]
    inertia: Vec3  # [kg m²] diag(Jxx, Jyy, Jzz)
    gravity: float  # [m/s²]
    geometry: Geometry
    attitude: AttitudeGains
    position: PositionGains
    path: str = ""  # where it was loaded from ("" when parsed from text)
    text: str = ""  # the TOML source, recorded in logs so a flight can be replayed

    @property
    def hover_thrust(self) -> float:
        """m g [N]."""
        return self.mass * self.gravity


_SECTIONS = {
    "vehicle": {"name", "mass", "inertia", "gravity"},
    "rotors": {
        "layout",
        "arm_length",
        "u_min",
        "u_max",
        "kappa",
        "time_constant",
        "thrust_model_factor",
        "positions",
        "spin",
    },
    "attitude": {"kp_xy", "kd_xy", "kp_z", "kd_z", "sigma_xy", "zeta_xy", "sigma_z", "zeta_z"},
    "position": {"sigma_xy", "zeta_xy", "sigma_z", "zeta_z"},
    "sim": None,  # owned by sitl/
}


_SHAPE_KEYS = ("sigma_xy", "zeta_xy", "sigma_z", "zeta_z")


class _Reader:
    def __init__(self, where: str, data: dict[str, Any]) -> None:
        self.where = where
        self.data = data

    def fail(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.where}: {key}: {msg}")

    def table(self, name: str, required: bool = True) -> dict[str, Any]:
        value = self.data.get(name)
        if value is None:
            if required:
                raise self.fail(f"[{name}]", "missing table")
            return {}
        if not isinstance(value, dict):
            raise self.fail(name, "must be a table")
        return value

    def _value(self, name: str, x: object, what: str) -> float:
        """One number of key ``name`` (``table.key``), checked against ``LIMITS[name]``."""
        if isinstance(x, bool) or not isinstance(x, int | float):
            raise self.fail(name, f"{what} must be a number, got {type(x).__name__} {x!r}")
        try:
            value = float(x)
        except OverflowError:
            value = math.inf
        limit = LIMITS[name]
        if not limit.admits(value):
            raise self.fail(name, f"{what} must be within {limit.text()}, got {x!r}")
        return value

    def number(self, table: str, key: str, default: float | None = None) -> float:
        t = self.table(table)
        name = f"{table}.{key}"
        if key not in t:
            if default is None:
                raise self.fail(name, "missing key")
            return default
        return self._value(name, t[key], "the value")

    def vector(self, table: str, key: str, n: int) -> tuple[float, ...]:
        t = self.table(table)
        name = f"{table}.{key}"
        if key not in t:
            raise self.fail(name, "missing key")
        value = t[key]
        if not isinstance(value, list) or len(value) != n:
            raise self.fail(name, f"must be a list of {n} numbers, got {value!r}")
        return tuple(self._value(name, x, "each entry") for x in value)


def _geometry(r: _Reader) -> Geometry:
    rotors = r.table("rotors")
    layout = rotors.get("layout", "plus")
    if layout not in LAYOUTS:
        raise r.fail("rotors.layout", f"must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    u_min = r.number("rotors", "u_min")
    u_max = r.number("rotors", "u_max")
    if u_min >= u_max:
        raise r.fail("rotors.u_min", f"must be below rotors.u_max ({u_max}), got {u_min}")
    kappa = r.number("rotors", "kappa")
    tau = r.number("rotors", "time_constant", default=0.0)
    fac = r.number("rotors", "thrust_model_factor", default=0.0)
    if layout == "custom":
        for key in ("positions", "spin"):
            if key not in rotors:
                raise r.fail(f"rotors.{key}", 'missing key (needed for layout = "custom")')
        raw = rotors["positions"]
        if not isinstance(raw, list) or len(raw) != 4:
            raise r.fail("rotors.positions", f"must list four [x, y] pairs, got {raw!r}")
        positions = []
        for p in raw:
            if not (isinstance(p, list) and len(p) == 2):
                raise r.fail("rotors.positions", f"each entry must be [x, y] in metres, got {p!r}")
            x, y = (r._value("rotors.positions", c, "each coordinate") for c in p)
            if math.hypot(x, y) < MIN_ARM:
                raise r.fail("rotors.positions", f"each rotor must be >= {MIN_ARM:g} m from the centre, got {p!r}")
            positions.append((x, y))
        spins = rotors["spin"]
        if not isinstance(spins, list) or len(spins) != 4 or any(s not in ("cw", "ccw") for s in spins):
            raise r.fail("rotors.spin", f'must list four of "cw"/"ccw", got {spins!r}')
        spin = tuple(1 if s == "cw" else -1 for s in spins)
        arm = max(math.hypot(x, y) for x, y in positions)
        if "arm_length" in rotors:
            arm = r.number("rotors", "arm_length")
        pos: tuple[tuple[float, float], ...] = tuple(positions)
    else:
        for key in ("positions", "spin"):
            if key in rotors:
                raise r.fail(f"rotors.{key}", f'only allowed with layout = "custom" (layout is "{layout}")')
        arm = r.number("rotors", "arm_length")
        pos, spin = plus_layout(arm) if layout == "plus" else x_layout(arm)
    try:
        return Geometry(layout, pos, spin, arm, u_min, u_max, kappa, tau, fac)
    except ValueError as exc:
        raise r.fail("rotors", str(exc)) from None


def _attitude(r: _Reader, inertia: Vec3) -> AttitudeGains:
    att = r.table("attitude")
    explicit = {"kp_xy", "kd_xy", "kp_z", "kd_z"}
    shaped = set(_SHAPE_KEYS)
    keys = set(att)
    if keys & explicit and keys & shaped:
        raise r.fail("attitude", "give either kp_xy/kd_xy/kp_z/kd_z or sigma_xy/zeta_xy/sigma_z/zeta_z, not both")
    if keys & shaped:
        s_xy, z_xy, s_z, z_z = (r.number("attitude", k) for k in _SHAPE_KEYS)
        return AttitudeGains.from_time_constants(inertia, s_xy, z_xy, s_z, z_z)
    return AttitudeGains(*(r.number("attitude", k) for k in ("kp_xy", "kd_xy", "kp_z", "kd_z")))


def parse_config(text: str, where: str = "<config>") -> VehicleConfig:
    """Parse and validate a vehicle config given as TOML text; ``where`` names it in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {exc}") from None
    r = _Reader(where, data)
    for section, value in data.items():
        if section not in _SECTIONS:
            raise r.fail(section, f"unknown table (known: {', '.join(sorted(_SECTIONS))})")
        allowed = _SECTIONS[section]
        if allowed is not None and isinstance(value, dict):
            for key in value:
                if key not in allowed:
                    raise r.fail(f"{section}.{key}", f"unknown key (known: {', '.join(sorted(allowed))})")
    vehicle = r.table("vehicle")
    name = vehicle.get("name", Path(where).stem)
    if not isinstance(name, str):
        raise r.fail("vehicle.name", f"must be a string, got {name!r}")
    mass = r.number("vehicle", "mass")
    inertia = r.vector("vehicle", "inertia", 3)
    gravity = r.number("vehicle", "gravity", default=9.81)
    geometry = _geometry(r)
    attitude = _attitude(r, inertia)  # type: ignore[arg-type]
    position = PositionGains(*(r.number("position", k) for k in _SHAPE_KEYS))
    if 4 * geometry.u_max <= mass * gravity:
        raise r.fail("rotors.u_max", f"four rotors at {geometry.u_max} N cannot lift {mass} kg")
    return VehicleConfig(name, mass, inertia, gravity, geometry, attitude, position, "", text)  # type: ignore[arg-type]


def load_config(path: str | os.PathLike[str]) -> VehicleConfig:
    """Load a vehicle config file; raises :class:`ConfigError` naming the file and the offending key."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read vehicle config: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a TOML text file (not UTF-8 at byte {exc.start}; a binary file?)") from None
    return dataclasses.replace(parse_config(text, str(p)), path=str(p))
