"""``NewestOnly``: at most one set point per spacing, the newest of any that come closer together.

Why: PX4 consumes set points at its own rate (SIH steps at 250 Hz, so at 1 kHz three of four are overwritten
unused), and a burst of puts is what made a Zenoh router stop forwarding to PX4's small-batch client for good
(bursts of 3+ within 1 ms, from a bridge catching up after a late cycle). A link holds back a set point that comes
less than ``spacing`` after the last one it sent and sends only the newest held one when the spacing has passed
(``due``, from the link's poll) — a catch-up burst becomes one set point, later, never several at once. The
spacing is ``SPACING`` control periods: regular cycles, late by up to a quarter period, pass untouched.
"""

from __future__ import annotations

import math
from typing import Generic, TypeVar

T = TypeVar("T")

SPACING = 0.75
"""The smallest interval between two set points sent, in control periods."""


class NewestOnly(Generic[T]):
    """Pacing for one set-point stream; ``spacing`` [s] (0: every set point goes at once, as in lockstep, where
    each one is a simulator step). Times are the caller's monotonic clock [s]."""

    def __init__(self, spacing: float) -> None:
        self.spacing = max(0.0, float(spacing))
        self.coalesced = 0  # set points replaced by a newer one before they were sent
        self._last = -math.inf
        self._pending: T | None = None

    def offer(self, item: T, now: float) -> T | None:
        """``item`` if it may go now (the caller sends it), else None: it is held, replacing an older held one."""
        if now >= self._last + self.spacing:
            if self._pending is not None:
                self.coalesced += 1
                self._pending = None
            self._last = now
            return item
        if self._pending is not None:
            self.coalesced += 1
        self._pending = item
        return None

    def due(self, now: float) -> T | None:
        """The held set point once the spacing has passed (the caller sends it), else None."""
        if self._pending is None or now < self._last + self.spacing:
            return None
        item, self._pending = self._pending, None
        self._last = now
        return item

    def due_at(self) -> float | None:
        """When the held set point is due [s], None when nothing is held."""
        return None if self._pending is None else self._last + self.spacing


__all__ = ["SPACING", "NewestOnly"]
