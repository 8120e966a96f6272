"""The optional parts of the install (``pip install 'tiltlink[EXTRA]'``) and the one-line hint a command gives
when the part it needs is missing.

The main install is what flying needs (MAVLink, Zenoh, MCAP recording, review without plots): on a companion
computer the sweep's compiler (numba and llvmlite, about 210 MB) and the live view's SDK (about 54 MB) are dead
weight. Which extras are present is found without importing them (``importlib.util.find_spec``: numba's import
alone costs about half a second). Standard library only, so every layer may use it.
"""

from __future__ import annotations

import importlib.util

__all__ = ["EXTRAS", "MissingExtra", "installed_extras", "missing_extra"]

EXTRAS: dict[str, tuple[str, ...]] = {
    "sweep": ("numba", "distributed"),
    "live": ("foxglove",),
    "plot": ("matplotlib",),
}
"""Extra name -> the top-level modules it brings (``[all]`` is every one of them)."""


class MissingExtra(ImportError):
    """A command needs an extra that is not installed; the message is the one line to show."""


def _present(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def installed_extras() -> list[str]:
    """The extras whose modules can all be imported, in ``EXTRAS`` order."""
    return [name for name, modules in EXTRAS.items() if all(_present(m) for m in modules)]


def missing_extra(extra: str, what: str, cause: BaseException | str = "") -> MissingExtra:
    """The error for ``what`` (e.g. "--live") needing ``extra``: ``--live needs the 'live' extra (no module named
    'foxglove'): pip install 'tiltlink[live]'``."""
    why = f" ({cause})" if str(cause) else ""
    return MissingExtra(f"{what} needs the '{extra}' extra{why}: pip install 'tiltlink[{extra}]'")
