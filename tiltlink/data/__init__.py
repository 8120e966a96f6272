"""The files that ship inside the package: the vehicle configs (``configs/*.toml``) and the Foxglove layout.

They live here, beside the code, so that an installed wheel flies from any directory; the clone's top-level
``configs/`` and ``layouts/`` are links to these folders, so the one copy is what the tests and a user read.

``--config`` takes a file path or the name of a bundled config: :func:`resolve_config` turns either into an
absolute path (the SITL child runs in another working directory), and names the bundled ones when neither fits.
Pure lookups over this package's folder: no module-level state, nothing read until asked.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CONFIGS_DIR", "DEFAULT_CONFIG", "LAYOUT", "UnknownConfig", "bundled_configs", "resolve_config"]

CONFIGS_DIR = Path(__file__).resolve().parent / "configs"
"""The bundled vehicle files, one ``NAME.toml`` each."""

LAYOUT = Path(__file__).resolve().parent / "layouts" / "tiltlink.json"
"""The Foxglove layout for tiltlink's logs."""

DEFAULT_CONFIG = "hummingbird"
"""The paper's vehicle (Table I), the default of ``run``, ``demo`` and the experiments."""


class UnknownConfig(ValueError):
    """``--config`` names neither a readable file nor a bundled config; the message lists the bundled ones."""


def bundled_configs() -> dict[str, Path]:
    """The bundled vehicle files by name (the file's stem), sorted by name."""
    return {p.stem: p for p in sorted(CONFIGS_DIR.glob("*.toml"))}


def resolve_config(text: str | os.PathLike[str]) -> Path:
    """An existing file as given (made absolute), else the bundled config of that name (``sih_quadx`` or
    ``sih_quadx.toml``); UnknownConfig naming the bundled ones otherwise."""
    path = Path(text)
    if path.is_file():
        return path.absolute()
    bundled = bundled_configs()
    name = path.stem if path.suffix == ".toml" and len(path.parts) == 1 else os.fspath(text)
    if name in bundled:
        return bundled[name]
    known = f"bundled: {', '.join(bundled) or 'none'}; tiltlink configs lists them"
    if len(path.parts) > 1 or path.suffix:
        raise UnknownConfig(f"{os.fspath(text)}: cannot read vehicle config: no such file ({known})")
    raise UnknownConfig(f"{name}: no bundled config of that name and no such file ({known})")
