"""Vehicle files (``configs/*.toml``) as the SITL reads them.

Tables ``[vehicle]`` and ``[rotors]`` are shared with tiltlink, ``[sim]`` belongs to the SITL, and
``[attitude]`` / ``[position]`` (tiltlink's controller gains) are checked (known keys, the limits below) but not
used, and ``[sim.autopilot]`` (the autopilot role's tunables) is read by :mod:`sitl.autopilot`. Any other table,
an unknown key, or a value beyond its limit raises :class:`ConfigError` naming the file and the key in one line
(``FILE: table.key: why``), as tiltlink's parser does.

Physical sanity limits, one rule per key (``LIMITS``; a deliberate twin of tiltlink's table in
``tiltlink/control/config.py``, which ``tests/test_twins.py`` holds equal to this one):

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

Unlike tiltlink, the SITL flies any number of rotors (``layout = "custom"``) and needs no lift margin.

Frames (the paper's): body x forward, y left, z up; inertial x north, y west, z up.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from typing import Any, NamedTuple

__all__ = ["LIMITS", "ConfigError", "Limit", "SimParams", "VehicleParams", "load_vehicle", "rotor_geometry"]

CW = 1
"""Spin of a rotor turning clockwise seen from above: yaw reaction torque +kappa*u (paper eq. (9))."""
CCW = -1
"""Spin of a rotor turning counter-clockwise seen from above: yaw reaction torque -kappa*u."""

# PX4's default SITL home (Zurich), the origin of HIL_STATE_QUATERNION's lat/lon/alt.
PX4_HOME_LAT_DEG = 47.397742
PX4_HOME_LON_DEG = 8.545594
PX4_HOME_ALT_M = 488.0


class ConfigError(ValueError):
    """A vehicle file that cannot be used; the message names the file and the offending key."""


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
}
"""The physical sanity limit of every number of ``[vehicle]``, ``[rotors]``, ``[attitude]``, ``[position]``."""
MIN_ARM = 1e-3
"""[m] the smallest distance of a rotor from the centre."""


@dataclass(frozen=True)
class SimParams:
    """The ``[sim]`` table: simulator-only options, all optional and off by default.

    Vectors are in the paper's frames: ``wind`` in the inertial frame (x north, y west, z up), the biases
    in the body frame (x forward, y left, z up).
    """

    physics_rate_hz: float = 1000.0
    """RK4 rate [Hz]: each physics substep is 1/physics_rate_hz [s]."""
    linear_drag: float = 0.0
    """Translational drag [N/(m/s)] on the air-relative velocity (PX4 SIH style): F = -c (v - wind)."""
    angular_damping: float = 0.0
    """Rotational damping [N m/(rad/s)]: tau = -d omega."""
    gyro_noise_density: float = 0.0
    """Gyro white noise [rad/s/sqrt(Hz)]; per sample sigma = density / sqrt(sample interval [s])."""
    accel_noise_density: float = 0.0
    """Accelerometer white noise [m/s^2/sqrt(Hz)]; per sample sigma = density / sqrt(interval [s])."""
    gyro_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant gyro bias [rad/s], body frame."""
    accel_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant accelerometer bias [m/s^2], body frame."""
    seed: int = 0
    """Seed of the noise and gust generators [-]: same seed, same run."""
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Constant wind [m/s], inertial frame; acts through ``linear_drag`` only."""
    gust_amplitude: float = 0.0
    """Gust amplitude [m/s] per inertial axis (sinusoid with a seeded phase per axis)."""
    gust_period: float = 0.0
    """Gust period [s]; required (> 0) when gust_amplitude > 0."""
    home_lat_deg: float = PX4_HOME_LAT_DEG
    """Latitude of the local origin [deg], for HIL_STATE_QUATERNION."""
    home_lon_deg: float = PX4_HOME_LON_DEG
    """Longitude of the local origin [deg]."""
    home_alt_m: float = PX4_HOME_ALT_M
    """Altitude of the local origin above mean sea level [m]; also sets the barometer's pressure."""


@dataclass(frozen=True)
class VehicleParams:
    """One vehicle: rigid body and rotors from ``[vehicle]``/``[rotors]``, simulator options from ``[sim]``."""

    name: str
    mass: float
    """[kg]"""
    inertia: tuple[float, float, float]
    """Principal moments Jxx, Jyy, Jzz [kg m^2] about the body axes."""
    gravity: float
    """[m/s^2]"""
    positions: tuple[tuple[float, float], ...]
    """Rotor positions (x forward, y left) [m], one per rotor, in output-channel order."""
    spin: tuple[int, ...]
    """+1 (CW seen from above: yaw torque +kappa u) or -1 (CCW), per rotor."""
    u_min: float
    """Minimum thrust of a running rotor [N]."""
    u_max: float
    """Maximum rotor thrust [N]."""
    kappa: float
    """Yaw reaction torque per unit thrust [N m/N]."""
    time_constant: float
    """First-order rotor lag [s]; 0 = instantaneous."""
    thrust_model_factor: float
    """PX4 THR_MDL_FAC f [-]: thrust/u_max = f c^2 + (1 - f) c for a normalized command c."""
    sim: SimParams = field(default_factory=SimParams)
    layout: str = "custom"
    """"plus", "x" or "custom" (informational; positions and spin are what count)."""
    arm_length: float = 0.0
    """Centre-to-rotor distance [m] for "plus"/"x"; 0 for "custom"."""

    @property
    def n_rotors(self) -> int:
        return len(self.positions)


def rotor_geometry(layout: str, arm_length: float) -> tuple[tuple[tuple[float, float], ...], tuple[int, ...]]:
    """Rotor positions [m] (x forward, y left) and spins for a named layout, in output-channel order.

    "plus": the paper's eq. (9) numbering: 1 at (+l, 0) CW, 2 at (0, +l) CCW, 3 at (-l, 0) CW, 4 at (0, -l) CCW.
    "x": PX4 quad_x output order: front-right CCW, rear-left CCW, front-left CW, rear-right CW, on the
    diagonals at ``arm_length`` from the centre.
    """
    ell = float(arm_length)
    if layout == "plus":
        return ((ell, 0.0), (0.0, ell), (-ell, 0.0), (0.0, -ell)), (CW, CCW, CW, CCW)
    if layout == "x":
        d = ell / math.sqrt(2.0)
        return ((d, -d), (-d, d), (d, d), (-d, -d)), (CCW, CCW, CW, CW)
    raise ValueError(f"unknown rotor layout {layout!r} (expected 'plus', 'x' or 'custom')")


_VEHICLE_KEYS = {"name", "mass", "inertia", "gravity"}
_ROTOR_KEYS = {"layout", "arm_length", "u_min", "u_max", "kappa", "time_constant", "thrust_model_factor"}
_ROTOR_KEYS |= {"positions", "spin"}
_SIM_KEYS = set(SimParams.__dataclass_fields__)
_GAIN_TABLES = {  # tiltlink's controller gains: checked, not used
    "attitude": {"kp_xy", "kd_xy", "kp_z", "kd_z", "sigma_xy", "zeta_xy", "sigma_z", "zeta_z"},
    "position": {"sigma_xy", "zeta_xy", "sigma_z", "zeta_z"},
}


class _Reader:
    """Typed access to one table, with errors that name the file and the key."""

    def __init__(self, path: str, table: str, data: dict[str, Any], allowed: set[str]) -> None:
        self.path, self.table, self.data = path, table, data
        for key in data:
            if key not in allowed:
                self.fail(key, f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def fail(self, key: str, why: str) -> None:
        raise ConfigError(f"{self.path}: {self.table}.{key}: {why}")

    def has(self, key: str) -> bool:
        return key in self.data

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        lo: float | None = None,
        lo_open: bool = False,
        hi: float | None = None,
    ) -> float:
        if key not in self.data:
            if default is None:
                self.fail(key, "missing (required)")
            return float(default)  # type: ignore[arg-type]
        value = self.data[key]
        limit = LIMITS.get(f"{self.table}.{key}")
        if limit is not None:
            return self.checked(key, value, limit, "the value")
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"expected a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            self.fail(key, f"must be finite, got {value!r}")
        if lo is not None and (x < lo or (lo_open and x == lo)):
            self.fail(key, f"must be {'>' if lo_open else '>='} {lo}, got {value!r}")
        if hi is not None and x > hi:
            self.fail(key, f"must be <= {hi}, got {value!r}")
        return x

    def checked(self, key: str, value: object, limit: Limit, what: str) -> float:
        """``value`` of ``key`` as a float within ``limit`` (``what``: "the value", "each entry", ...)."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"{what} must be a number, got {type(value).__name__} {value!r}")
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not limit.admits(x):
            self.fail(key, f"{what} must be within {limit.text()}, got {value!r}")
        return x

    def integer(self, key: str, default: int) -> int:
        value = self.data.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"expected an integer, got {value!r}")
        return int(value)

    def vector3(
        self, key: str, default: tuple[float, float, float] | None = None, *, positive: bool = False
    ) -> tuple[float, float, float]:
        if key not in self.data:
            if default is None:
                self.fail(key, "missing (required)")
            return default  # type: ignore[return-value]
        value = self.data[key]
        limit = LIMITS.get(f"{self.table}.{key}")
        if limit is not None:
            if not (isinstance(value, list) and len(value) == 3):
                self.fail(key, f"expected [x, y, z] numbers, got {value!r}")
            x, y, z = (self.checked(key, v, limit, "each entry") for v in value)
            return x, y, z
        ok = isinstance(value, list) and len(value) == 3
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in value)
        if not ok or not all(math.isfinite(float(x)) for x in value):
            self.fail(key, f"expected [x, y, z] of finite numbers, got {value!r}")
        if positive and not all(float(x) > 0.0 for x in value):
            self.fail(key, f"all three must be > 0, got {value!r}")
        return float(value[0]), float(value[1]), float(value[2])

    def string(self, key: str, default: str | None = None) -> str:
        if key not in self.data:
            if default is None:
                self.fail(key, "missing (required)")
            return default  # type: ignore[return-value]
        value = self.data[key]
        if not isinstance(value, str):
            self.fail(key, f"expected a string, got {value!r}")
        return value


def _custom_geometry(r: _Reader) -> tuple[tuple[tuple[float, float], ...], tuple[int, ...]]:
    if not r.has("positions"):
        r.fail("positions", 'missing (required for layout = "custom")')
    if not r.has("spin"):
        r.fail("spin", 'missing (required for layout = "custom")')
    raw_pos, raw_spin = r.data["positions"], r.data["spin"]
    positions: list[tuple[float, float]] = []
    if not isinstance(raw_pos, list) or not raw_pos:
        r.fail("positions", f"expected [[x, y], ...], got {raw_pos!r}")
    for item in raw_pos:
        if not (isinstance(item, list) and len(item) == 2):
            r.fail("positions", f"expected [[x, y], ...], got {raw_pos!r}")
        x, y = (r.checked("positions", c, LIMITS["rotors.positions"], "each coordinate") for c in item)
        if math.hypot(x, y) < MIN_ARM:
            r.fail("positions", f"each rotor must be >= {MIN_ARM:g} m from the centre, got {item!r}")
        positions.append((x, y))
    if not isinstance(raw_spin, list) or len(raw_spin) != len(positions):
        r.fail("spin", f"expected {len(positions)} entries 'cw'/'ccw' (one per position), got {raw_spin!r}")
    spin: list[int] = []
    for s in raw_spin:
        if s not in ("cw", "ccw"):
            r.fail("spin", f"entries must be 'cw' or 'ccw', got {s!r}")
        spin.append(CW if s == "cw" else CCW)
    return tuple(positions), tuple(spin)


def _sim_params(r: _Reader) -> SimParams:
    d = SimParams()
    gust_amplitude = r.number("gust_amplitude", d.gust_amplitude, lo=0.0)
    gust_period = r.number("gust_period", d.gust_period, lo=0.0)
    if gust_amplitude > 0.0 and gust_period <= 0.0:
        r.fail("gust_period", "must be > 0 when gust_amplitude > 0")
    linear_drag = r.number("linear_drag", d.linear_drag, lo=0.0)
    wind = r.vector3("wind", d.wind)
    if (any(wind) or gust_amplitude > 0.0) and linear_drag == 0.0:
        r.fail("wind" if any(wind) else "gust_amplitude", "wind acts through linear_drag, which is 0")
    return SimParams(
        physics_rate_hz=r.number("physics_rate_hz", d.physics_rate_hz, lo=0.0, lo_open=True),
        linear_drag=linear_drag,
        angular_damping=r.number("angular_damping", d.angular_damping, lo=0.0),
        gyro_noise_density=r.number("gyro_noise_density", d.gyro_noise_density, lo=0.0),
        accel_noise_density=r.number("accel_noise_density", d.accel_noise_density, lo=0.0),
        gyro_bias=r.vector3("gyro_bias", d.gyro_bias),
        accel_bias=r.vector3("accel_bias", d.accel_bias),
        seed=r.integer("seed", d.seed),
        wind=wind,
        gust_amplitude=gust_amplitude,
        gust_period=gust_period,
        home_lat_deg=r.number("home_lat_deg", d.home_lat_deg, lo=-90.0, hi=90.0),
        home_lon_deg=r.number("home_lon_deg", d.home_lon_deg, lo=-180.0, hi=180.0),
        home_alt_m=r.number("home_alt_m", d.home_alt_m),
    )


def load_vehicle(path: str | os.PathLike[str]) -> VehicleParams:
    """Read a vehicle file; raises :class:`ConfigError` (naming the file and the key) if it is unusable."""
    p = os.fspath(path)
    try:
        with open(p, "rb") as fh:
            doc = tomllib.load(fh)
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a TOML text file (not UTF-8 at byte {exc.start}; a binary file?)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    for table, value in doc.items():
        if table in ("vehicle", "rotors", "sim") or table in _GAIN_TABLES:
            if not isinstance(value, dict):
                raise ConfigError(f"{p}: {table}: expected a table [{table}]")
            continue
        raise ConfigError(f"{p}: {table}: unknown table or top-level key (expected [vehicle], [rotors], [sim])")
    for table in ("vehicle", "rotors"):
        if table not in doc:
            raise ConfigError(f"{p}: [{table}]: missing table (required)")
    veh = _Reader(p, "vehicle", doc["vehicle"], _VEHICLE_KEYS)
    rot = _Reader(p, "rotors", doc["rotors"], _ROTOR_KEYS)
    sim_table = dict(doc.get("sim", {}))
    autopilot = sim_table.pop("autopilot", None)  # [sim.autopilot] belongs to sitl.autopilot: accepted, ignored
    if autopilot is not None and not isinstance(autopilot, dict):
        raise ConfigError(f"{p}: [sim] autopilot: expected a table [sim.autopilot]")
    sim = _Reader(p, "sim", sim_table, _SIM_KEYS)
    for table, keys in _GAIN_TABLES.items():
        gains = _Reader(p, table, doc.get(table, {}), keys)
        for key in gains.data:
            gains.number(key)

    stem = os.path.splitext(os.path.basename(p))[0]
    layout = rot.string("layout")
    if layout in ("plus", "x"):
        for key in ("positions", "spin"):
            if rot.has(key):
                rot.fail(key, f'only allowed with layout = "custom" (layout is {layout!r})')
        arm_length = rot.number("arm_length")
        positions, spin = rotor_geometry(layout, arm_length)
    elif layout == "custom":
        if rot.has("arm_length"):
            rot.fail("arm_length", 'not used with layout = "custom" (give positions)')
        arm_length = 0.0
        positions, spin = _custom_geometry(rot)
    else:
        rot.fail("layout", f"expected 'plus', 'x' or 'custom', got {layout!r}")
        raise AssertionError  # unreachable
    u_min = rot.number("u_min")
    u_max = rot.number("u_max")
    if u_min >= u_max:
        rot.fail("u_min", f"must be below rotors.u_max ({u_max}), got {u_min}")
    return VehicleParams(
        name=veh.string("name", stem),
        mass=veh.number("mass"),
        inertia=veh.vector3("inertia"),
        gravity=veh.number("gravity", 9.81),
        positions=positions,
        spin=spin,
        u_min=u_min,
        u_max=u_max,
        kappa=rot.number("kappa"),
        time_constant=rot.number("time_constant", 0.0),
        thrust_model_factor=rot.number("thrust_model_factor", 0.0),
        sim=_sim_params(sim),
        layout=layout,
        arm_length=arm_length,
    )
