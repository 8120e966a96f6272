"""When the bridge reads and sets PX4's parameters in a flight, and what each failure exits with.

At connect (every output mode against an autopilot, not a simulator): the vehicle check and the rate-loop
report (``tiltlink.px4.vehicle_check``), PX4's units handed to the link; a mismatch or an unreadable parameter
exits 2. ``--px4-rate-gains match`` then first writes PX4's originals to ``params_file``
(``tiltlink.px4.params_file``; ``tiltlink px4-params restore FILE`` puts them back after a kill -9) and sets the
matched values, each echo checked, before arming. ``restore`` (the bridge calls it on every exit path while the
link is open) sets every changed parameter back; a failure says how to restore by hand.

``--skip-vehicle-check``: nothing is read for ``keep`` (autopilots without these parameters); ``match`` still
reads the rate loop's parameters (it must restore them) and uses the config's geometry for the units.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

from tiltlink.bridge.options import EXIT_USAGE, BridgeError, BridgeOptions
from tiltlink.control.geometry import Geometry
from tiltlink.control.laws import AttitudeGains
from tiltlink.link.errors import ParamError
from tiltlink.link.vehicle import ParameterAccess, ParameterService, SetpointLink, Tick, VehicleConnection
from tiltlink.log import FlightRecorder
from tiltlink.px4.params_file import write_params_file
from tiltlink.px4.units import AllocatorUnits
from tiltlink.px4.vehicle import Px4Vehicle, matched_rate_params
from tiltlink.px4.vehicle_check import (
    METADATA,
    SKIP_HINT,
    ParamValues,
    VehicleMismatch,
    check_vehicle,
    matched_line,
    read_vehicle_params,
    restore_hint,
)


class ParameterLink(VehicleConnection, SetpointLink, ParameterAccess, Protocol):
    """The parts of a link this needs: who it is (``simulator``, ``url``, ``poll``), its encoder (for PX4's
    units) and its parameters."""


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
        self.originals: ParamValues = {}
        self.restored = False
        self._service: ParameterService | None = None
        self._link: ParameterLink | None = None

    @property
    def match(self) -> bool:
        return self.opts.px4_rate_gains == "match"

    def connect(self, link: ParameterLink, tick: Tick) -> None:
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

        def get_many(names: tuple[str, ...]) -> dict[str, float | int]:
            try:
                return svc.get_many(names)
            except ParamError as exc:  # ParamMissing (PARAM_ERROR) or no answer
                raise BridgeError(f"vehicle check: {exc}; {SKIP_HINT}", EXIT_USAGE) from None

        values = read_vehicle_params(get_many, opts.vehicle_check)
        try:
            check = check_vehicle(values, self.geometry, self.gains, opts.vehicle_check)
        except VehicleMismatch as exc:
            raise BridgeError(str(exc), EXIT_USAGE) from None
        self.units, self.vehicle = check.units, check.vehicle
        self.say(check.units_line, "INFO")
        link.encoder.use_units(check.units)
        self.say(check.rate_loop_line, "INFO" if self.match else "WARN")
        meta = check.metadata(opts.px4_rate_gains)
        if self.match:
            target = matched_rate_params(self.gains, check.units)
            self._apply(svc, values, target, link.url)
            meta.update(originals=dict(self.originals), matched=target, params_file=opts.params_file)
        self.rec.metadata(METADATA, meta)

    def _apply(self, svc: ParameterService, values: ParamValues, target: dict[str, float], url: str) -> None:
        if not self.originals:  # the first connect: PX4's own values (a reconnect reads ours back)
            self.originals = {name: values[name] for name in target}
        path = self.opts.params_file
        if path:
            try:
                write_params_file(path, url, self.opts.target_system, self.originals, time.time())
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
        self.say(matched_line(target, path), "INFO")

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
                hint = restore_hint(self.opts.params_file)
                self.say(f"could not restore PX4's {name}: {exc}; restore with: {hint}", "ERROR")
                return False
        self.restored = True
        self.say(f"PX4's rate-loop parameters restored ({len(self.originals)} values)", "INFO")
        return True


__all__ = ["ParameterLink", "VehicleParams"]
