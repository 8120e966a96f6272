"""What a flight log says about itself: the ``tiltlink`` metadata record, and where a log goes by default."""

from __future__ import annotations

import dataclasses
import datetime
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tiltlink import __version__
from tiltlink.log.encode import metadata_strings

if TYPE_CHECKING:
    from tiltlink.control.config import VehicleConfig
    from tiltlink.control.controller import ControllerOptions

#: name of the MCAP metadata record a Recorder writes (``version`` is always in it)
METADATA_NAME = "tiltlink"


def flight_metadata(
    config: VehicleConfig,
    options: ControllerOptions,
    *,
    output: str,
    scenario: str,
    command_line: Sequence[str] | None = None,
    start_time: float | None = None,
    **extra: Any,
) -> dict[str, str]:
    """The ``tiltlink`` metadata record for a flight: everything `tiltlink replay` needs to rebuild the
    controller (config TOML, controller options, output mode) plus what a reader wants to see first.

    ``extra`` (e.g. ``max_rate=30.0``, ``control_rate=1000``) is stored too, dicts/lists as JSON.
    """
    geometry = config.geometry
    opts = dataclasses.asdict(options) if dataclasses.is_dataclass(options) else dict(vars(options))
    when = time.time() if start_time is None else start_time
    meta: dict[str, Any] = {
        "version": __version__,
        "command_line": json.dumps(list(sys.argv if command_line is None else command_line)),
        "config_path": str(config.path),
        "config_toml": str(config.text),
        "vehicle": str(config.name),
        "gains": {
            "attitude": dataclasses.asdict(config.attitude),
            "position": dataclasses.asdict(config.position),
        },
        "output": output,
        "law": str(opts.get("law", "")),
        "allocation": str(opts.get("allocation", "")),
        "controller_options": opts,
        "scenario": scenario,
        "start_time": datetime.datetime.fromtimestamp(when, datetime.UTC).isoformat(),
        "u_min": repr(float(geometry.u_min)),
        "u_max": repr(float(geometry.u_max)),
        "n_rotors": str(int(geometry.n_rotors)),
    }
    meta.update(extra)
    return metadata_strings(meta)


def default_log_path(scenario: str, when: float | None = None, directory: str = "logs") -> Path:
    """``logs/<scenario>-<YYYYmmdd-HHMMSS>.mcap`` (UTC) for a scenario name or CSV path."""
    stem = Path(scenario).stem
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(time.time() if when is None else when))
    return Path(directory) / f"{stem}-{stamp}.mcap"
