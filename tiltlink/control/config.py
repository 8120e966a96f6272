"""Vehicle configuration: a vehicle file (parsed and checked by ``tiltlink.wire.vehicle_config``, the schema and
limits shared with the SITL) turned into the frozen :class:`VehicleConfig` the controller uses.

What tiltlink needs beyond the file's schema: four rotors and a non-singular mixer, ``[attitude]`` either as
gains (kp_xy, kd_xy, kp_z, kd_z) or as time constants and damping ratios for (37)-(38) (not both), the four
``[position]`` shaping keys of (48) (and, optionally, the integral's ``integral_time``, ``integral_zone``,
``integral_limit``, ``integral_speed``, ``integral_bias_time``: :class:`IntegralGains`; and ``linear_drag``,
the drag the position loop feeds forward, beyond the paper: :mod:`tiltlink.control.position`), and 4 u_max > m g.
Errors are the schema's: one line, ``FILE: table.key: why``.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

from tiltlink.control.geometry import Geometry
from tiltlink.control.laws import AttitudeGains
from tiltlink.control.position_integral import IntegralGains
from tiltlink.control.quat import Vec3
from tiltlink.data import UnknownConfig, resolve_config
from tiltlink.wire.vehicle_config import (
    LIMITS,
    ConfigError,
    Limit,
    VehicleFile,
    load_vehicle_file,
    parse_vehicle_text,
)

__all__ = [
    "LIMITS",
    "AttitudeGains",
    "ConfigError",
    "Geometry",
    "IntegralGains",
    "Limit",
    "PositionGains",
    "VehicleConfig",
    "config_from_file",
    "load_config",
    "parse_config",
]

_SHAPE_KEYS = ("sigma_xy", "zeta_xy", "sigma_z", "zeta_z")
_GAIN_KEYS = ("kp_xy", "kd_xy", "kp_z", "kd_z")
_INTEGRAL_KEYS = ("time", "zone", "limit", "speed", "bias_time")


@dataclass(frozen=True)
class PositionGains:
    """Second-order error shaping (48) per axis: time constants σ [s] and damping ratios ζ [-]; and the integral
    action's tuning, used only with ``ControllerOptions(position_integral=True)`` (beyond the paper)."""

    sigma_xy: float
    zeta_xy: float
    sigma_z: float
    zeta_z: float
    integral: IntegralGains = dataclasses.field(default_factory=IntegralGains)
    linear_drag: float = 0.0
    """[N/(m/s)] the vehicle's linear drag c that (48) feeds forward as (c/m) v (beyond the paper; 0: (48)
    exactly). ``[position] linear_drag``: tiltlink's model of the vehicle, apart from the SITL's ``[sim]``."""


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


def _required(vf: VehicleFile, table: str, keys: tuple[str, ...]) -> tuple[float, ...]:
    given = vf.attitude if table == "attitude" else vf.position
    for key in keys:
        if key not in given:
            raise ConfigError(f"{vf.where}: {table}.{key}: missing key")
    return tuple(given[k] for k in keys)


def _attitude(vf: VehicleFile) -> AttitudeGains:
    keys = set(vf.attitude)
    if keys & set(_GAIN_KEYS) and keys & set(_SHAPE_KEYS):
        raise ConfigError(
            f"{vf.where}: attitude: give either kp_xy/kd_xy/kp_z/kd_z or sigma_xy/zeta_xy/sigma_z/zeta_z, not both"
        )
    if keys & set(_SHAPE_KEYS):
        return AttitudeGains.from_time_constants(vf.inertia, *_required(vf, "attitude", _SHAPE_KEYS))
    return AttitudeGains(*_required(vf, "attitude", _GAIN_KEYS))


def config_from_file(vf: VehicleFile) -> VehicleConfig:
    """tiltlink's vehicle from a parsed vehicle file; ConfigError for what tiltlink cannot fly."""
    if vf.layout == "custom" and len(vf.positions) != 4:
        raise ConfigError(f"{vf.where}: rotors.positions: must list four [x, y] pairs, got {len(vf.positions)}")
    try:
        geometry = Geometry(
            vf.layout, vf.positions, vf.spin, vf.arm_length, vf.u_min, vf.u_max, vf.kappa, vf.time_constant,
            vf.thrust_model_factor,
        )  # fmt: skip
    except ValueError as exc:
        raise ConfigError(f"{vf.where}: rotors: {exc}") from None
    attitude = _attitude(vf)
    integral = IntegralGains(
        **{k: vf.position[f"integral_{k}"] for k in _INTEGRAL_KEYS if f"integral_{k}" in vf.position}
    )
    drag = vf.position.get("linear_drag", 0.0)
    position = PositionGains(*_required(vf, "position", _SHAPE_KEYS), integral, drag)
    if 4 * geometry.u_max <= vf.mass * vf.gravity:
        raise ConfigError(f"{vf.where}: rotors.u_max: four rotors at {geometry.u_max} N cannot lift {vf.mass} kg")
    return VehicleConfig(vf.name, vf.mass, vf.inertia, vf.gravity, geometry, attitude, position, "", vf.text)


def parse_config(text: str, where: str = "<config>") -> VehicleConfig:
    """Parse and validate a vehicle config given as TOML text; ``where`` names it in error messages."""
    return config_from_file(parse_vehicle_text(text, where))


def load_config(path: str | os.PathLike[str]) -> VehicleConfig:
    """Load a vehicle file given by path or as a bundled config's name (``sih_quadx``); raises
    :class:`ConfigError` naming the file and the offending key, or the bundled names when neither fits. The
    config's ``path`` is the absolute one (the SITL child runs in another directory)."""
    try:
        resolved = resolve_config(path)
    except UnknownConfig as exc:
        raise ConfigError(str(exc)) from None
    cfg = config_from_file(load_vehicle_file(resolved))
    return dataclasses.replace(cfg, path=os.fspath(resolved))
