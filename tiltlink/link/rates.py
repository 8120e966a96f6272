"""Measured arrival rates per message name (wall clock), for the reports and the summary."""

from __future__ import annotations


class RateMeter:
    """Counts messages per name and measures their mean arrival rate [Hz] (wall clock)."""

    __slots__ = ("counts", "first", "last")

    def __init__(self) -> None:
        self.counts: dict[str, int] = {}
        self.first: dict[str, float] = {}
        self.last: dict[str, float] = {}

    def add(self, name: str, now: float) -> None:
        n = self.counts.get(name)
        if n is None:
            self.counts[name] = 1
            self.first[name] = now
        else:
            self.counts[name] = n + 1
        self.last[name] = now

    def rate(self, name: str) -> float:
        """Mean rate [Hz] of ``name`` between its first and last arrival (0 if fewer than 2)."""
        n = self.counts.get(name, 0)
        if n < 2:
            return 0.0
        span = self.last[name] - self.first[name]
        return (n - 1) / span if span > 0 else 0.0

    def rates(self, min_count: int = 5) -> dict[str, float]:
        """Mean rates [Hz] of every message seen at least ``min_count`` times (fewer give no useful rate)."""
        return {name: round(self.rate(name), 1) for name in sorted(self.counts) if self.counts[name] >= min_count}


__all__ = ["RateMeter"]
