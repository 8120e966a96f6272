"""What every experiment shares: the vehicle files, the result type, and JSON-safe numbers."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tiltlink.control.config import VehicleConfig, load_config
from tiltlink.data import CONFIGS_DIR, resolve_config
from tiltlink.data import DEFAULT_CONFIG as DEFAULT_NAME

DEFAULT_CONFIG = CONFIGS_DIR / f"{DEFAULT_NAME}.toml"


@dataclass
class Result:
    """An experiment's outcome: metrics per case, claims as data, and the traces for plots and recording."""

    name: str
    cases: dict[str, dict[str, float]]
    claims: list[dict[str, Any]]
    traces: list[Any] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)  # experiment-specific arrays for the plots

    @property
    def passed(self) -> bool:
        return all(c["pass"] for c in self.claims)

    def as_json(self) -> dict[str, Any]:
        return {"cases": _safe(self.cases), "claims": _safe(self.claims)}


def _safe(x: Any) -> Any:
    """Replace inf/NaN by None (JSON has no infinities)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_safe(v) for v in x]
    return x


def config_path(path: str | Path | None = None) -> Path:
    """The vehicle file to use: ``path`` (a file or a bundled config's name) or the bundled hummingbird; raises
    UnknownConfig (a ValueError) listing the bundled ones."""
    return resolve_config(path) if path else DEFAULT_CONFIG


def load(path: str | Path | None = None) -> tuple[VehicleConfig, Any]:
    """The controller's config and the SITL's vehicle parameters from the same file."""
    from sitl.config import load_vehicle

    p = config_path(path)
    return load_config(p), load_vehicle(p)
