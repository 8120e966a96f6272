"""The vehicle file (``configs/*.toml``): its schema, its limits and one parser, for tiltlink and the SITL.

Tables: ``[vehicle]`` (name, mass, inertia, gravity, the PX4 airframe it stands for), ``[rotors]`` (layout,
geometry, thrust limits, κ, lag, thrust curve), ``[attitude]`` / ``[position]`` (tiltlink's controller gains:
known keys and limits checked here, which keys are required is tiltlink.control's), ``[sim]`` (the SITL's: handed
over as a table, parsed by the SITL with :class:`TableReader`). Any other table, an unknown key, a value beyond
its limit raises :class:`ConfigError` with one line, ``FILE: table.key: why``.

Every number is checked against its physical sanity limit, one rule per key (``LIMITS``):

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
position.integral_time            (0, 100]            s
position.integral_zone, _limit    (0, 100]            m
position.integral_speed           (0, 100]            m/s
position.integral_bias_time       [0, 100]            s (0: no velocity-bias observer)
position.linear_drag              [0, 1e4]            N/(m/s) (0: no drag feed-forward)
================================  ==================  =========================================

``layout = "custom"`` takes any number of rotors (the SITL flies them; tiltlink allocates four and says so).
Frames (the paper's): body x forward, y left, z up.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

__all__ = [
    "CCW", "CW", "LAYOUTS", "LIMITS", "MIN_ARM", "ConfigError", "Limit", "TableReader", "VehicleFile",
    "load_vehicle_file", "parse_vehicle_text", "plus_layout", "rotor_layout", "x_layout",
]  # fmt: skip

CW = 1
"""Spin of a rotor turning clockwise seen from above: yaw reaction torque +κ u (paper eq. (9))."""
CCW = -1
"""Spin of a rotor turning counter-clockwise seen from above: yaw reaction torque -κ u."""
LAYOUTS = ("plus", "x", "custom")
MIN_ARM = 1e-3
"""[m] the smallest distance of a rotor from the centre."""


class ConfigError(ValueError):
    """A vehicle file that cannot be used; the message is one line naming the file and the key."""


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
    "position.integral_time": Limit(0.0, 100.0, True, "s"),
    "position.integral_zone": Limit(0.0, 100.0, True, "m"),
    "position.integral_limit": Limit(0.0, 100.0, True, "m"),
    "position.integral_speed": Limit(0.0, 100.0, True, "m/s"),
    "position.integral_bias_time": Limit(0.0, 100.0, False, "s"),
    "position.linear_drag": Limit(0.0, 1e4, False, "N s/m"),
}
"""The physical sanity limit of every number of ``[vehicle]``, ``[rotors]``, ``[attitude]``, ``[position]``."""

_KEYS: dict[str, set[str]] = {
    "vehicle": {"name", "mass", "inertia", "gravity", "px4_airframe"},
    "rotors": {"layout", "arm_length", "u_min", "u_max", "kappa", "time_constant", "thrust_model_factor"}
    | {"positions", "spin"},
    "attitude": {"kp_xy", "kd_xy", "kp_z", "kd_z", "sigma_xy", "zeta_xy", "sigma_z", "zeta_z"},
    "position": {"sigma_xy", "zeta_xy", "sigma_z", "zeta_z"}
    | {"integral_time", "integral_zone", "integral_limit", "integral_speed", "integral_bias_time", "linear_drag"},
}
_TABLES = (*_KEYS, "sim")

Positions = tuple[tuple[float, float], ...]


def plus_layout(arm_length: float) -> tuple[Positions, tuple[int, ...]]:
    """The paper's plus layout (Fig. 2, eq. (9)): 1 at (+l, 0) cw, 2 at (0, +l) ccw, 3 at (-l, 0) cw, 4 at
    (0, -l) ccw."""
    a = float(arm_length)
    return ((a, 0.0), (0.0, a), (-a, 0.0), (0.0, -a)), (CW, CCW, CW, CCW)


def x_layout(arm_length: float) -> tuple[Positions, tuple[int, ...]]:
    """PX4's quad_x in its output order: front-right ccw, rear-left ccw, front-left cw, rear-right cw, on the
    diagonals at ``arm_length`` from the centre."""
    a = float(arm_length) / math.sqrt(2.0)
    return ((a, -a), (-a, a), (a, a), (-a, -a)), (CCW, CCW, CW, CW)


def rotor_layout(layout: str, arm_length: float) -> tuple[Positions, tuple[int, ...]]:
    """Rotor positions [m] (x forward, y left) and spins of a named layout ("plus" or "x"), in output order."""
    if layout == "plus":
        return plus_layout(arm_length)
    if layout == "x":
        return x_layout(arm_length)
    raise ValueError(f"unknown rotor layout {layout!r} (expected 'plus' or 'x')")


class TableReader:
    """Typed, checked access to one table of a vehicle file; every error is ``FILE: table.key: why``.

    A key with an entry in ``LIMITS`` is checked against it; other numbers against the ``lo``/``hi`` given.
    """

    def __init__(self, where: str, table: str, data: dict[str, Any], allowed: set[str]) -> None:
        self.where, self.table, self.data = where, table, data
        for key in data:
            if key not in allowed:
                raise self.fail(key, f"unknown key (known: {', '.join(sorted(allowed))})")

    def fail(self, key: str, why: str) -> ConfigError:
        """The error naming ``table.key`` (raise it)."""
        return ConfigError(f"{self.where}: {self.table}.{key}: {why}")

    def has(self, key: str) -> bool:
        return key in self.data

    def checked(self, key: str, value: object, limit: Limit, what: str = "the value") -> float:
        """``value`` of ``key`` as a float within ``limit`` (``what``: "the value", "each entry", ...)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"{what} must be a number, got {type(value).__name__} {value!r}")
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not limit.admits(x):
            raise self.fail(key, f"{what} must be within {limit.text()}, got {value!r}")
        return x

    def number(
        self, key: str, default: float | None = None, *, lo: float = -math.inf, lo_open: bool = False,
        hi: float = math.inf,
    ) -> float:  # fmt: skip
        """The number ``key`` (``default`` when absent; absent without a default: an error)."""
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing key")
            return float(default)
        limit = LIMITS.get(f"{self.table}.{key}") or Limit(lo, hi, lo_open, "-")
        x = self.checked(key, self.data[key], limit)
        if not math.isfinite(x):
            raise self.fail(key, f"must be finite, got {self.data[key]!r}")
        return x

    def integer(self, key: str, default: int) -> int:
        value = self.data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"must be an integer, got {value!r}")
        return int(value)

    def vector3(self, key: str, default: tuple[float, float, float] | None = None) -> tuple[float, float, float]:
        """Three finite numbers (each within ``LIMITS`` when the key has one)."""
        if key not in self.data:
            if default is None:
                raise self.fail(key, "missing key")
            return default
        value = self.data[key]
        if not isinstance(value, list) or len(value) != 3:
            raise self.fail(key, f"must be a list of 3 numbers, got {value!r}")
        limit = LIMITS.get(f"{self.table}.{key}") or Limit(-math.inf, math.inf, False, "-")
        x, y, z = (self.checked(key, v, limit, "each entry") for v in value)
        if not all(math.isfinite(c) for c in (x, y, z)):
            raise self.fail(key, f"each entry must be finite, got {value!r}")
        return x, y, z

    def string(self, key: str, default: str) -> str:
        value = self.data.get(key, default)
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {value!r}")
        return value


@dataclass(frozen=True)
class VehicleFile:
    """A vehicle file's tables, parsed and checked: the rigid body, the rotors, the gains given, the raw [sim].

    Rotor positions [m] (x forward, y left) and spins (+1 cw, -1 ccw) are in output-channel order, also for the
    named layouts; ``arm_length`` [m] is the given one, or for "custom" without one the largest centre-to-rotor
    distance.
    """

    where: str
    text: str
    name: str
    mass: float  # [kg]
    inertia: tuple[float, float, float]  # [kg m²] Jxx, Jyy, Jzz
    gravity: float  # [m/s²]
    layout: str
    arm_length: float  # [m]
    positions: Positions
    spin: tuple[int, ...]
    u_min: float  # [N]
    u_max: float  # [N]
    kappa: float  # [N m/N]
    time_constant: float  # [s]
    thrust_model_factor: float  # [-]
    attitude: dict[str, float]  # the [attitude] keys given, checked against LIMITS
    position: dict[str, float]  # the [position] keys given, checked against LIMITS
    sim: dict[str, Any]  # the [sim] table as written (the SITL's)
    px4_airframe: str = ""  # the PX4 airframe this vehicle stands for ("" = none); shown by ``tiltlink configs``

    def reader(self, table: str, data: dict[str, Any], allowed: set[str]) -> TableReader:
        """A reader for another table of this file (the SITL's [sim]), with the same error format."""
        return TableReader(self.where, table, data, allowed)


def _custom_rotors(r: TableReader) -> tuple[Positions, tuple[int, ...]]:
    for key in ("positions", "spin"):
        if not r.has(key):
            raise r.fail(key, 'missing key (needed for layout = "custom")')
    raw, spins = r.data["positions"], r.data["spin"]
    if not isinstance(raw, list) or not raw:
        raise r.fail("positions", f"must list [x, y] pairs, got {raw!r}")
    positions = []
    for p in raw:
        if not (isinstance(p, list) and len(p) == 2):
            raise r.fail("positions", f"each entry must be [x, y] in metres, got {p!r}")
        x, y = (r.checked("positions", c, LIMITS["rotors.positions"], "each coordinate") for c in p)
        if math.hypot(x, y) < MIN_ARM:
            raise r.fail("positions", f"each rotor must be >= {MIN_ARM:g} m from the centre, got {p!r}")
        positions.append((x, y))
    if not isinstance(spins, list) or len(spins) != len(positions) or any(s not in ("cw", "ccw") for s in spins):
        raise r.fail("spin", f'must list {len(positions)} of "cw"/"ccw" (one per position), got {spins!r}')
    return tuple(positions), tuple(CW if s == "cw" else CCW for s in spins)


def parse_vehicle_text(text: str, where: str = "<config>") -> VehicleFile:
    """Parse and check a vehicle file given as TOML text; ``where`` names it in error messages."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {exc}") from None
    for table, value in doc.items():
        if table not in _TABLES:
            raise ConfigError(f"{where}: {table}: unknown table (known: {', '.join(sorted(_TABLES))})")
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: {table}: must be a table [{table}]")
    for table in ("vehicle", "rotors"):
        if table not in doc:
            raise ConfigError(f"{where}: [{table}]: missing table")
    veh, rot = (TableReader(where, t, doc[t], _KEYS[t]) for t in ("vehicle", "rotors"))
    gains = {t: TableReader(where, t, doc.get(t, {}), _KEYS[t]) for t in ("attitude", "position")}
    layout = rot.string("layout", "plus")
    if layout not in LAYOUTS:
        raise rot.fail("layout", f"must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    if layout == "custom":
        positions, spin = _custom_rotors(rot)
        arm = rot.number("arm_length") if rot.has("arm_length") else max(math.hypot(x, y) for x, y in positions)
    else:
        for key in ("positions", "spin"):
            if rot.has(key):
                raise rot.fail(key, f'only allowed with layout = "custom" (layout is "{layout}")')
        arm = rot.number("arm_length")
        positions, spin = rotor_layout(layout, arm)
    u_min, u_max = rot.number("u_min"), rot.number("u_max")
    if u_min >= u_max:
        raise rot.fail("u_min", f"must be below rotors.u_max ({u_max}), got {u_min}")
    return VehicleFile(
        where=where,
        text=text,
        name=veh.string("name", Path(where).stem),
        mass=veh.number("mass"),
        inertia=veh.vector3("inertia"),
        gravity=veh.number("gravity", 9.81),
        layout=layout,
        arm_length=arm,
        positions=positions,
        spin=spin,
        u_min=u_min,
        u_max=u_max,
        kappa=rot.number("kappa"),
        time_constant=rot.number("time_constant", 0.0),
        thrust_model_factor=rot.number("thrust_model_factor", 0.0),
        attitude={k: gains["attitude"].number(k) for k in gains["attitude"].data},
        position={k: gains["position"].number(k) for k in gains["position"].data},
        sim=dict(doc.get("sim", {})),
        px4_airframe=veh.string("px4_airframe", ""),
    )


def load_vehicle_file(path: str | os.PathLike[str]) -> VehicleFile:
    """Read and parse a vehicle file; ConfigError naming the file (and the key) if it cannot be used."""
    p = os.fspath(path)
    try:
        text = Path(p).read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read vehicle config: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a TOML text file (not UTF-8 at byte {exc.start}; a binary file?)") from None
    return parse_vehicle_text(text, p)
