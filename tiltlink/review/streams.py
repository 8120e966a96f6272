"""Constant-memory accumulators of the review's numbers, fed one message at a time in file order
(`tiltlink.review.summary`): gaps of a time series, time to settle, error statistics over a window that is
known only at the end of the log."""

from __future__ import annotations

from dataclasses import dataclass, field

from tiltlink.log.stats import Moments


class Gaps:
    """Count, first and last time and the largest gap between consecutive times [ns] in arrival order (a
    time that goes back gives a negative gap, as on the list of times)."""

    __slots__ = ("count", "first", "gap", "gap_at", "last")

    def __init__(self) -> None:
        self.count = 0
        self.first = 0
        self.last = 0
        self.gap: int | None = None  # [ns]
        self.gap_at = 0  # [ns] time at which the largest gap starts

    def add(self, t_ns: int) -> None:
        if self.count:
            g = t_ns - self.last
            if self.gap is None or g > self.gap:
                self.gap, self.gap_at = g, self.last
        else:
            self.first = t_ns
        self.last = t_ns
        self.count += 1

    def table(self, offset_s: float) -> dict[str, float | int | None]:
        """count, rate [Hz], largest gap [s] and when it starts [s of flight time: log time - ``offset_s``]."""
        first, last = self.first * 1e-9 - offset_s, self.last * 1e-9 - offset_s
        return {
            "count": self.count,
            "rate_hz": (self.count - 1) / (last - first) if self.count > 1 and last > first else None,
            "max_gap_s": None if self.gap is None else self.gap * 1e-9,
            "max_gap_at_s": None if self.gap is None else self.gap_at * 1e-9 - offset_s,
        }


class SortedGaps:
    """The largest gap and the gaps over ``over_ns`` of the sorted union of times that come nearly in order
    [ns]: a time before the newest one seen only counts (it cannot split a gap already measured; exact when
    the times come in order, as a log's set points do)."""

    __slots__ = ("count", "gap", "gap_at", "newest", "over", "over_ns")

    def __init__(self, over_ns: int) -> None:
        self.count = 0
        self.newest: int | None = None
        self.gap: int | None = None
        self.gap_at = 0
        self.over = 0
        self.over_ns = over_ns

    def add(self, t_ns: int) -> None:
        self.count += 1
        if self.newest is None:
            self.newest = t_ns
            return
        if t_ns <= self.newest:
            if self.gap is None:
                self.gap, self.gap_at = 0, t_ns
            return
        g = t_ns - self.newest
        if self.gap is None or g > self.gap:
            self.gap, self.gap_at = g, self.newest
        if g > self.over_ns:
            self.over += 1
        self.newest = t_ns


@dataclass
class Settle:
    """Time to settle of one error series in a window: from the window's start until |e| stays in ``band``."""

    band: float
    n: int = 0
    first_t: float = 0.0
    out_seen: bool = False  # a sample outside the band
    ends_out: bool = False  # the newest sample is outside
    after_out: float | None = None  # time of the sample after the newest one outside [s]

    def add(self, t: float, e: float) -> None:
        if not self.n:
            self.first_t = t
        self.n += 1
        if abs(e) > self.band:
            self.out_seen, self.ends_out, self.after_out = True, True, None
        elif self.ends_out:
            self.after_out, self.ends_out = t, False

    def extend(self, later: Settle) -> None:
        """Append the samples of ``later`` (which came after these)."""
        if not later.n:
            return
        if not self.n:
            self.first_t = later.first_t
        if later.out_seen:
            self.out_seen, self.ends_out, self.after_out = True, later.ends_out, later.after_out
        elif self.ends_out:
            self.after_out, self.ends_out = later.first_t, False
        self.n += later.n

    def seconds(self, t0: float) -> float | None:
        """[s] from ``t0``; 0 when never outside, None when outside at the end (or no samples)."""
        if not self.n:
            return None
        if not self.out_seen:
            return 0.0
        return None if self.ends_out else (None if self.after_out is None else self.after_out - t0)


@dataclass
class Errors:
    """RMS and max of the reduced-attitude, yaw and position errors and their settle times over a run of
    /tiltlink/errors samples."""

    settle_pos_m: float
    settle_deg: float
    red: Moments = field(default_factory=Moments)
    yaw: Moments = field(default_factory=Moments)
    pos: Moments = field(default_factory=Moments)
    xyz: list[Moments] = field(default_factory=lambda: [Moments(), Moments(), Moments()])
    settle: dict[str, Settle] = field(default_factory=dict)
    newest_t: float = float("-inf")

    def __post_init__(self) -> None:
        self.settle = {
            "pos": Settle(self.settle_pos_m),
            "red": Settle(self.settle_deg),
            "yaw": Settle(self.settle_deg),
        }

    def add(self, t: float, red: float, yaw: float, pos: float, xyz: list[float]) -> None:
        red, yaw = abs(red), abs(yaw)
        self.red.add(red)
        self.yaw.add(yaw)
        self.pos.add(pos)
        for m, x in zip(self.xyz, xyz, strict=False):
            m.add(x)
        self.settle["pos"].add(t, pos)
        self.settle["red"].add(t, red)
        self.settle["yaw"].add(t, yaw)
        self.newest_t = max(self.newest_t, t)

    def extend(self, later: Errors) -> None:
        """Append the samples of ``later`` (moments merged by their sums; max, settle times kept exact)."""
        for mine, theirs in ((self.red, later.red), (self.yaw, later.yaw), (self.pos, later.pos),
                             *zip(self.xyz, later.xyz, strict=True)):  # fmt: skip
            mine.merge(theirs)
        for k, s in self.settle.items():
            s.extend(later.settle[k])
        self.newest_t = max(self.newest_t, later.newest_t)

    @property
    def n(self) -> int:
        return self.red.n


class ErrorWindow:
    """The errors over the ``scenario`` phase of the reference, which is known only at the end of the log:
    samples are accepted when a scenario reference at or after their time has been seen (the reference of a
    cycle is logged before its errors), held as a pending run otherwise, and that run is taken in when a later
    scenario reference comes (the phase came back) or dropped at the end (after the window)."""

    def __init__(self, settle_pos_m: float, settle_deg: float) -> None:
        self._new = lambda: Errors(settle_pos_m, settle_deg)
        self.inside = self._new()
        self.pending = self._new()
        self.t0: float | None = None  # first scenario reference [s]
        self.t1: float | None = None  # newest scenario reference [s]

    def reference(self, t: float) -> None:
        """A scenario-phase reference at ``t`` [s]."""
        if self.t0 is None:
            self.t0 = t
        self.t1 = t
        if self.pending.n and self.pending.newest_t <= t:
            self.inside.extend(self.pending)
            self.pending = self._new()

    def add(self, t: float, red: float, yaw: float, pos: float, xyz: list[float]) -> None:
        if self.t0 is None or t < self.t0:
            return
        (self.inside if self.t1 is not None and t <= self.t1 else self.pending).add(t, red, yaw, pos, xyz)
