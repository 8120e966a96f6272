"""How the command line talks to people: one ``tiltlink: error: ...`` line per expected failure."""

from __future__ import annotations

import sys


def err(text: str) -> None:
    print(f"tiltlink: error: {text}", file=sys.stderr, flush=True)


__all__ = ["err"]
