"""The vehicle check at connect time and the keep / match / restore policy for PX4's rate loop (issue 13).

At connect (every output mode against an autopilot): read CA_ROTOR_COUNT, CA_ROTORn_PX/PY/KM/CT and the rate
loop's parameters (``tiltlink.link.px4_vehicle.LOOP_PARAMS``); refuse to fly, exit 2, with one line naming the
rotor when PX4's geometry is not the config's; take PX4's normalization from PX4's geometry and the config's
rotors (``rates`` thrust, ``torque-thrust`` all axes), say it once and record it (metadata ``tiltlink.px4``).

``--px4-rate-gains keep`` (default) says how far PX4's proportional rate gain is from the law's K_d per axis.
``match`` first writes the original values to ``params_file`` (JSON; ``tiltlink px4-params restore FILE`` puts
them back after a kill -9), then sets P = K_d / unit, K 1, I, D, FF 0 and MC_YAW_TQ_CUTOFF 0, each echo checked,
before arming. ``restore`` (the bridge calls it on every exit path while the link is open) sets every changed
parameter back; a failure says how to restore by hand.

``--skip-vehicle-check``: nothing is read for ``keep`` (autopilots without these parameters); ``match`` still
reads the rate loop's parameters (it must restore them) and uses the config's geometry for the units.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import Any

from tiltlink.bridge.options import EXIT_USAGE, BridgeError, BridgeOptions
from tiltlink.control.geometry import Geometry
from tiltlink.control.laws import AttitudeGains
from tiltlink.link.errors import ParamError
from tiltlink.link.px4_units import AllocatorUnits, allocator_units
from tiltlink.link.px4_vehicle import (
    LOOP_PARAMS,
    Px4Vehicle,
    layout_mismatch,
    matched_rate_params,
    rate_loop_fractions,
    rate_loop_report,
    rotor_params,
    units_line,
)
from tiltlink.link.vehicle import ParameterService, Tick, VehicleLink
from tiltlink.log import FlightRecorder

METADATA = "tiltlink.px4"
SKIP_HINT = "pass --skip-vehicle-check for an autopilot that does not expose them"


def write_params_file(path: str, url: str, target_system: int, originals: dict[str, float | int]) -> None:
    """The originals as JSON (written whole to a temporary file, then renamed: never half a file)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    doc = {"autopilot": url, "target_system": target_system, "written_unix": time.time(), "originals": originals}
    tmp = f"{path}.tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(doc, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_params_file(path: str) -> dict[str, float | int]:
    """The originals of a ``write_params_file`` file (ValueError when it is not one)."""
    with open(path, encoding="utf-8") as f:
        doc = json.load(f)
    originals = doc.get("originals") if isinstance(doc, dict) else None
    if not isinstance(originals, dict) or not all(
        isinstance(k, str) and isinstance(v, (int, float)) and not isinstance(v, bool) for k, v in originals.items()
    ):
        raise ValueError(f"{path}: not a px4-params file (no 'originals' of names and numbers)")
    return originals


class VehicleParams:
    """What the bridge does with the autopilot's parameters for one flight (see the module doc)."""

    def __init__(
        self,
        opts: BridgeOptions,
        geometry: Geometry,
        gains: AttitudeGains,
        say: Callable[[str, str], None],
        rec: FlightRecorder,
    ) -> None:
        if opts.px4_rate_gains not in ("keep", "match"):
            raise ValueError(f"--px4-rate-gains: expected keep or match, got {opts.px4_rate_gains!r}")
        self.opts = opts
        self.geometry = geometry
        self.gains = gains
        self.say = say
        self.rec = rec
        self.units: AllocatorUnits | None = None
        self.vehicle: Px4Vehicle | None = None
        #: parameters changed by match -> their values before (kept across reconnects: never the matched ones)
        self.originals: dict[str, float | int] = {}
        self.restored = False
        self._service: ParameterService | None = None
        self._link: VehicleLink | None = None

    @property
    def match(self) -> bool:
        return self.opts.px4_rate_gains == "match"

    def _read(self, svc: ParameterService, names: tuple[str, ...]) -> dict[str, float | int]:
        try:
            return svc.get_many(names)
        except ParamError as exc:  # ParamMissing (PARAM_ERROR) or no answer
            raise BridgeError(f"vehicle check: {exc}; {SKIP_HINT}", EXIT_USAGE) from None

    def connect(self, link: VehicleLink, tick: Tick) -> None:
        """Read, compare, set the units, and (match) set the rate loop. Raises BridgeError (exit 2)."""
        opts = self.opts
        if link.simulator:
            return  # we are the simulator's autopilot: there is no PX4 to read
        svc = link.parameters(tick)
        if svc is None:
            if self.match:
                raise BridgeError(f"--px4-rate-gains match needs the autopilot's parameters: no parameter service "
                                  f"over {link.url} (use keep)", EXIT_USAGE)  # fmt: skip
            self.say(f"vehicle check skipped: no parameter service over {link.url}", "WARN")
            return
        self._service, self._link = svc, link
        if not opts.vehicle_check and not self.match:
            self.say("vehicle check skipped (--skip-vehicle-check): PX4's CA_ROTOR* and rate loop not read", "WARN")
            return
        values: dict[str, float | int] = {}
        if opts.vehicle_check:
            values.update(self._read(svc, ("CA_ROTOR_COUNT",)))
            values.update(self._read(svc, rotor_params(int(values["CA_ROTOR_COUNT"]))))
        values.update(self._read(svc, LOOP_PARAMS))
        meta: dict[str, Any] = {"params": values, "rate_gains": opts.px4_rate_gains}
        if opts.vehicle_check:
            vehicle = Px4Vehicle.from_params(values)
            problem = layout_mismatch(vehicle, self.geometry)
            if problem is not None:
                raise BridgeError(f"config against the vehicle: {problem}", EXIT_USAGE)
            self.units = allocator_units(self.geometry, vehicle.rotors)
            self.say(units_line(self.units), "INFO")
        else:
            vehicle = Px4Vehicle((), values)
            self.units = allocator_units(self.geometry)
            self.say(f"{units_line(self.units)} (the config's geometry: --skip-vehicle-check)", "INFO")
        self.vehicle = vehicle
        link.encoder.use_units(self.units)
        meta["units"] = self.units._asdict()
        fractions = rate_loop_fractions(vehicle, self.gains, self.units)
        meta["rate_loop_fraction_of_kd"] = dict(zip(("roll", "pitch", "yaw"), fractions, strict=True))
        self.say(rate_loop_report(vehicle, self.gains, self.units), "INFO" if self.match else "WARN")
        if self.match:
            self._apply(svc, values, link.url)
            meta["originals"] = dict(self.originals)
            meta["matched"] = matched_rate_params(self.gains, self.units)
            meta["params_file"] = opts.params_file
        self.rec.metadata(METADATA, meta)

    def _apply(self, svc: ParameterService, values: dict[str, float | int], url: str) -> None:
        assert self.units is not None
        target = matched_rate_params(self.gains, self.units)
        if not self.originals:  # the first connect: PX4's own values (a reconnect reads ours back)
            self.originals = {name: values[name] for name in target}
        path = self.opts.params_file
        if path:
            try:
                write_params_file(path, url, self.opts.target_system, self.originals)
            except OSError as exc:
                raise BridgeError(
                    f"cannot write {path} (the originals, before changing PX4): {exc}", EXIT_USAGE
                ) from None
        self.restored = False
        for name, value in target.items():
            try:
                svc.set(name, value)
            except (ParamError, ValueError) as exc:
                self.restore()
                raise BridgeError(f"--px4-rate-gains match: {exc}", EXIT_USAGE) from None
        p = (target["MC_ROLLRATE_P"], target["MC_PITCHRATE_P"], target["MC_YAWRATE_P"])
        self.say(f"PX4's rate loop set to the law's K_d: MC_ROLLRATE_P {p[0]:.4f}, MC_PITCHRATE_P {p[1]:.4f}, "
                 f"MC_YAWRATE_P {p[2]:.4f}, I, D, FF 0, K 1, MC_YAW_TQ_CUTOFF 0 (originals in {path or 'the log'}; "
                 "restored at the end)", "INFO")  # fmt: skip

    def restore(self) -> bool:
        """Set every changed parameter back (polling the link only, no set points). True when all echoed; on the
        first failure says how to restore by hand and returns False. Idempotent."""
        if not self.originals or self.restored or self._service is None or self._link is None:
            return True
        link = self._link
        svc = link.parameters(lambda dt: link.poll(dt))  # no control cycles while restoring: the flight is over
        assert svc is not None
        for name, value in self.originals.items():
            try:
                svc.set(name, value)
            except (ParamError, ValueError) as exc:
                hint = f"tiltlink px4-params restore {self.opts.params_file}" if self.opts.params_file else "by hand"
                self.say(f"could not restore PX4's {name}: {exc}; restore with: {hint}", "ERROR")
                return False
        self.restored = True
        self.say(f"PX4's rate-loop parameters restored ({len(self.originals)} values)", "INFO")
        return True


__all__ = ["METADATA", "VehicleParams", "read_params_file", "write_params_file"]
