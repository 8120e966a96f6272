"""The file of PX4's original rate-loop values, written before ``--px4-rate-gains match`` changes anything
(``logs/<run>-px4-params.json``) and read by ``tiltlink px4-params restore FILE`` (e.g. after a kill -9).

JSON: ``{"autopilot": url, "target_system": n, "written_unix": t, "originals": {name: value}}``; only
``originals`` is read back. The caller passes the time: this package reads no clock.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping


def write_params_file(
    path: str, url: str, target_system: int, originals: Mapping[str, float | int], written_unix: float
) -> None:
    """The originals as JSON (written whole to a temporary file, then renamed: never half a file)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    doc = {"autopilot": url, "target_system": target_system, "written_unix": written_unix,
           "originals": dict(originals)}  # fmt: skip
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


__all__ = ["read_params_file", "write_params_file"]
