"""Summary statistics of logged series, shared by the bridge's flight summary and `tiltlink review`."""

from __future__ import annotations

import math
from collections.abc import Iterable


def percentile(values: Iterable[float], p: float) -> float | None:
    """The ``p``-th percentile (0 <= p <= 100) of ``values`` (sorted or not) by the nearest-rank method: the
    smallest value with at least ``p`` % of the values at or below it, i.e. the ``ceil(p / 100 * n)``-th
    smallest (the smallest for p = 0). Always one of the values, never interpolated. None when there are none.
    """
    s = sorted(values)
    if not s:
        return None
    k = min(len(s) - 1, max(0, math.ceil(p / 100.0 * len(s)) - 1))
    return s[k]
