"""The vehicle check at connect time and the plan of ``--px4-rate-gains match``: pure functions over the values
PX4 reported for its parameters (the bridge reads them through a link's parameter service and says the lines).

At connect (every output mode against an autopilot): CA_ROTOR_COUNT, then CA_ROTORn_PX/PY/KM/CT, then the rate
loop's parameters (``LOOP_PARAMS``) are read (``read_vehicle_params``); a config whose rotors PX4's geometry
contradicts is refused with one line naming the rotor (``VehicleMismatch``); PX4's normalization comes from PX4's
geometry and the config's rotors (``rates`` thrust, ``torque-thrust`` all axes), said once and recorded
(metadata ``METADATA``), with how far PX4's proportional rate gain is from the law's K_d per axis.

``match`` sets P = K_d / unit, K 1, I, D, FF 0 and MC_YAW_TQ_CUTOFF 0 (``matched_rate_params``), keeping PX4's
own values of those from the first connect (a reconnect reads the matched ones back). Without the geometry
(``--skip-vehicle-check``) only the rate loop is read and the units are the config's geometry as PX4 would
describe it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from tiltlink.control.geometry import Geometry
from tiltlink.control.laws import AttitudeGains
from tiltlink.px4.units import AllocatorUnits, allocator_units
from tiltlink.px4.vehicle import (
    LOOP_PARAMS,
    Px4Vehicle,
    layout_mismatch,
    rate_loop_fractions,
    rate_loop_report,
    rotor_params,
    units_line,
)

#: the log's metadata record of the check (what was read, the units, and for match the originals)
METADATA = "tiltlink.px4"
#: the remedy when PX4 does not have (or does not answer) the parameters read
SKIP_HINT = "pass --skip-vehicle-check for an autopilot that does not expose them"

ParamValues = dict[str, float | int]


class VehicleMismatch(ValueError):
    """PX4's CA_ROTOR* contradict the config's rotors; the message is one line naming the rotor."""


@dataclass(frozen=True)
class VehicleCheck:
    """What the values say: PX4's vehicle, the units to normalize set points with, and the lines to say."""

    vehicle: Px4Vehicle
    units: AllocatorUnits
    #: the normalization, said once (INFO)
    units_line: str
    #: PX4's proportional rate gain over the law's K_d (roll, pitch, yaw; 1.0 = equal)
    fractions: tuple[float, float, float]
    #: how far PX4's rate loop is from K_d and what else it adds (WARN with keep, INFO with match)
    rate_loop_line: str

    def metadata(self, rate_gains: str) -> dict[str, Any]:
        """The record of the check (``METADATA``) before match adds its originals and targets."""
        return {
            "params": dict(self.vehicle.values),
            "rate_gains": rate_gains,
            "units": self.units._asdict(),
            "rate_loop_fraction_of_kd": dict(zip(("roll", "pitch", "yaw"), self.fractions, strict=True)),
        }


def read_vehicle_params(
    get_many: Callable[[tuple[str, ...]], Mapping[str, float | int]], with_geometry: bool
) -> ParamValues:
    """Every value the check needs, through ``get_many(names)``: with the geometry CA_ROTOR_COUNT first, then that
    many rotors' CA_ROTORn_PX/PY/KM/CT, then ``LOOP_PARAMS`` (always: match must restore them)."""
    values: ParamValues = {}
    if with_geometry:
        values.update(get_many(("CA_ROTOR_COUNT",)))
        values.update(get_many(rotor_params(int(values["CA_ROTOR_COUNT"]))))
    values.update(get_many(LOOP_PARAMS))
    return values


def check_vehicle(
    values: Mapping[str, float | int], geometry: Geometry, gains: AttitudeGains, with_geometry: bool
) -> VehicleCheck:
    """The check of ``values`` (``read_vehicle_params``) against the config. Raises VehicleMismatch."""
    if with_geometry:
        vehicle = Px4Vehicle.from_params(values)
        problem = layout_mismatch(vehicle, geometry)
        if problem is not None:
            raise VehicleMismatch(f"config against the vehicle: {problem}")
        units = allocator_units(geometry, vehicle.rotors)
        line = units_line(units)
    else:
        vehicle = Px4Vehicle((), dict(values))
        units = allocator_units(geometry)
        line = f"{units_line(units)} (the config's geometry: --skip-vehicle-check)"
    fractions = rate_loop_fractions(vehicle, gains, units)
    return VehicleCheck(vehicle, units, line, fractions, rate_loop_report(vehicle, gains, units))


def matched_line(target: Mapping[str, float], params_file: str | None) -> str:
    """What match set, said once before arming."""
    p = (target["MC_ROLLRATE_P"], target["MC_PITCHRATE_P"], target["MC_YAWRATE_P"])
    return (
        f"PX4's rate loop set to the law's K_d: MC_ROLLRATE_P {p[0]:.4f}, MC_PITCHRATE_P {p[1]:.4f}, "
        f"MC_YAWRATE_P {p[2]:.4f}, I, D, FF 0, K 1, MC_YAW_TQ_CUTOFF 0 (originals in {params_file or 'the log'}; "
        "restored at the end)"
    )


def restore_hint(params_file: str | None) -> str:
    """How to put PX4's originals back by hand when the bridge could not."""
    return f"tiltlink px4-params restore {params_file}" if params_file else "by hand"


__all__ = [
    "METADATA",
    "SKIP_HINT",
    "VehicleCheck",
    "VehicleMismatch",
    "check_vehicle",
    "matched_line",
    "read_vehicle_params",
    "restore_hint",
]
