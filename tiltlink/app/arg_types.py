"""argparse types shared by the commands: a bad number is a usage error (exit 2) before anything starts."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["int_in", "positive"]


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not (math.isfinite(x) and x > 0.0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return x


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """argparse type: an integer within [lo, hi]."""

    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if not lo <= x <= hi:
            raise argparse.ArgumentTypeError(f"must be within {lo}..{hi}, got {x}")
        return x

    return parse
