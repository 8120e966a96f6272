"""The autopilot role's options: the PX4 versions it imitates and its tunables, the optional ``[sim.autopilot]``
table of a vehicle file (PX4 parameter names in comments; sitl.config reads the rest of the file)."""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field
from typing import Any

from sitl.autopilot.streams import DEFAULT_RATES_HZ, STREAM_NAMES
from sitl.config import VehicleParams, load_vehicle
from sitl.px4 import modes as pm
from sitl.px4.control import AttitudeGains, RateGains
from tiltlink.wire.vehicle_config import ConfigError

__all__ = [
    "PROFILES",
    "AutopilotConfig",
    "load_autopilot_config",
    "load_vehicle_with_autopilot",
    "parse_autopilot_table",
    "with_overrides",
]

PROFILES = ("px4-1.14", "px4-1.13")
"""The PX4 versions the autopilot can imitate (``--profile``)."""


@dataclass(frozen=True)
class AutopilotConfig:
    """The autopilot's tunables (optional ``[sim.autopilot]`` table; PX4 parameter names in comments)."""

    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    rate: RateGains = field(default_factory=RateGains)
    """Unscaled PX4 defaults; scaled to the vehicle's inertia unless ``scale_rate_gains`` is False."""
    scale_rate_gains: bool = True
    airmode: int = 0
    """MC_AIRMODE: 0 disabled, 1 roll/pitch, 2 roll/pitch/yaw."""
    commander: pm.CommanderParams = field(default_factory=pm.CommanderParams)
    rates_hz: dict[int, float] = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    yaw_torque_cutoff_hz: float = 0.0
    """MC_YAW_TQ_CUTOFF [Hz]: first-order low-pass on the rate loop's yaw torque (0: off)."""
    ca_km: float | None = None
    """|CA_ROTORn_KM| [N m/N] reported (None: the vehicle's kappa); the normalized allocation of a symmetric
    quad does not depend on it (PX4's SIH airframe says 0.05 while its motors give 0.1 N m / 5 N = 0.02)."""
    ca_ct: float | None = None
    """CA_ROTORn_CT reported (None: u_max, the thrust at full output [N]; PX4's SIH airframe says 6.5)."""


def _triple(d: dict[str, Any], key: str, default: tuple[float, float, float]) -> tuple[float, float, float]:
    v = d.get(key, default)
    if not (isinstance(v, list | tuple) and len(v) == 3 and all(isinstance(x, int | float) for x in v)):
        raise ConfigError(f"[sim.autopilot] {key}: expected [roll, pitch, yaw] numbers, got {v!r}")
    if not all(math.isfinite(float(x)) for x in v):
        raise ConfigError(f"[sim.autopilot] {key}: must be finite")
    return float(v[0]), float(v[1]), float(v[2])


def _num(d: dict[str, Any], key: str, default: float, lo: float = 0.0) -> float:
    v = d.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(float(v)) or float(v) < lo:
        raise ConfigError(f"[sim.autopilot] {key}: expected a finite number >= {lo}, got {v!r}")
    return float(v)


_AP_KEYS = {
    "att_p", "yaw_weight", "rate_max_deg", "rate_p", "rate_i", "rate_d", "rate_ff", "rate_int_lim",
    "scale_rate_gains", "airmode", "com_of_loss_t", "failsafe", "disarm_preflight", "disarm_land", "rates",
    "yaw_tq_cutoff", "ca_km", "ca_ct",
}  # fmt: skip


def parse_autopilot_table(d: dict[str, Any]) -> AutopilotConfig:
    """Build an :class:`AutopilotConfig` from the ``[sim.autopilot]`` table (keys: see the vehicle configs)."""
    for key in d:
        if key not in _AP_KEYS:
            raise ConfigError(f"[sim.autopilot] {key}: unknown key (allowed: {', '.join(sorted(_AP_KEYS))})")
    ag0, rg0, cp0 = AttitudeGains(), RateGains(), pm.CommanderParams()
    rmax = _triple(d, "rate_max_deg", tuple(math.degrees(x) for x in ag0.rate_max))  # type: ignore[arg-type]
    att = AttitudeGains(
        p=_triple(d, "att_p", ag0.p),
        yaw_weight=_num(d, "yaw_weight", ag0.yaw_weight),
        rate_max=(math.radians(rmax[0]), math.radians(rmax[1]), math.radians(rmax[2])),
    )
    rate = RateGains(
        p=_triple(d, "rate_p", rg0.p),
        i=_triple(d, "rate_i", rg0.i),
        d=_triple(d, "rate_d", rg0.d),
        ff=_triple(d, "rate_ff", rg0.ff),
        int_lim=_triple(d, "rate_int_lim", rg0.int_lim),
    )
    airmode = d.get("airmode", 0)
    if airmode not in (0, 1, 2):
        raise ConfigError(f"[sim.autopilot] airmode: expected 0, 1 or 2, got {airmode!r}")
    fs = d.get("failsafe", cp0.failsafe.value)
    try:
        action = pm.FailsafeAction(fs)
    except ValueError:
        raise ConfigError(f"[sim.autopilot] failsafe: expected rtl, hold, land or disarm, got {fs!r}") from None
    commander = pm.CommanderParams(
        offboard_loss_timeout=_num(d, "com_of_loss_t", cp0.offboard_loss_timeout),
        failsafe=action,
        disarm_preflight=_num(d, "disarm_preflight", cp0.disarm_preflight),
        disarm_land=_num(d, "disarm_land", cp0.disarm_land),
    )
    rates = dict(DEFAULT_RATES_HZ)
    raw_rates = d.get("rates", {})
    if not isinstance(raw_rates, dict):
        raise ConfigError("[sim.autopilot] rates: expected a table of message name = Hz")
    for name in raw_rates:
        if name not in STREAM_NAMES:
            raise ConfigError(f"[sim.autopilot.rates] {name}: unknown stream (allowed: {', '.join(STREAM_NAMES)})")
        rates[STREAM_NAMES[name]] = _num(raw_rates, name, 0.0)
    scale = d.get("scale_rate_gains", True)
    if not isinstance(scale, bool):
        raise ConfigError("[sim.autopilot] scale_rate_gains: expected true or false")
    cutoff = _num(d, "yaw_tq_cutoff", 0.0)
    ca_km = _num(d, "ca_km", 0.0) if "ca_km" in d else None
    ca_ct = _num(d, "ca_ct", 0.0) if "ca_ct" in d else None
    return AutopilotConfig(att, rate, scale, int(airmode), commander, rates, cutoff, ca_km, ca_ct)


def load_autopilot_config(path: str | os.PathLike[str]) -> AutopilotConfig:
    """The ``[sim.autopilot]`` table of a vehicle file (defaults when absent)."""
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    table = doc.get("sim", {}).get("autopilot", {})
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [sim] autopilot: expected a table [sim.autopilot]")
    return parse_autopilot_table(table)


def load_vehicle_with_autopilot(path: str | os.PathLike[str]) -> tuple[VehicleParams, AutopilotConfig]:
    """Vehicle params (sitl.config, which ignores ``[sim.autopilot]``) and the autopilot config from one file."""
    return load_vehicle(path), load_autopilot_config(path)


def with_overrides(
    config: AutopilotConfig,
    *,
    failsafe: str | None = None,
    offboard_loss_timeout: float | None = None,
    airmode: int | None = None,
) -> AutopilotConfig:
    """``config`` with the command line's ``--failsafe`` (a FailsafeAction value), ``--of-loss-t`` [s] and
    ``--airmode`` where given (None or "": keep the file's)."""
    c = config.commander
    commander = dataclasses.replace(
        c,
        offboard_loss_timeout=c.offboard_loss_timeout if offboard_loss_timeout is None else offboard_loss_timeout,
        failsafe=pm.FailsafeAction(failsafe) if failsafe else c.failsafe,
    )
    return dataclasses.replace(config, airmode=config.airmode if airmode is None else airmode, commander=commander)
