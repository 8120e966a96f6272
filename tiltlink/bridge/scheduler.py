"""When the bridge runs a control cycle: on each telemetry step (lockstep, event-driven) or on a timer deadline.

Pure (the caller passes ``now`` [s, monotonic]). ``TimerTicks`` keeps deadlines on a fixed grid (first call + k
periods). A cycle that runs late is one cycle, now; the deadlines that passed meanwhile are skipped and counted
(``skipped``), never made up: PX4 consumes one set point per step of its own, so several sent back to back are
wasted at best, and bursts of three or more puts have stalled PX4's Zenoh client. The next deadline is the first
on the grid at least half a period after ``now``, so no two cycles run closer together than half a period.
"""

from __future__ import annotations


class TimerTicks:
    """A fixed-period schedule: ``due(now)`` is True at most once per deadline, and once for any number of
    deadlines that passed since the last due one."""

    __slots__ = ("late", "next_tick", "period", "skipped")

    def __init__(self, period: float) -> None:
        self.period = float(period)
        self.next_tick = 0.0  # 0: not started; the first call is due at once
        self.late = False  # the last due cycle ran a period or more after the deadline it was due for first
        self.skipped = 0  # deadlines that passed without a cycle of their own

    def due(self, now: float) -> bool:
        """True when a deadline has passed: run one cycle now; the next deadline is the grid's first at least half a
        period after ``now`` (the ones before it are ``skipped``); ``late``: a period or more behind."""
        tick = self.next_tick
        if now < tick:
            return False
        period = self.period
        if not tick:
            self.next_tick = now + period
            self.late = False
            return True
        behind = int((now - tick) // period)  # later deadlines that passed too: this cycle is for the newest
        missed = behind
        tick += (behind + 1) * period
        if tick - now < 0.5 * period:  # a late cycle is not followed by another within half a period
            tick += period
            missed += 1
        self.next_tick = tick
        self.skipped += missed
        self.late = behind > 0
        return True

    def wait(self, now: float) -> float:
        """How long [s] until the next deadline (0 when one is due)."""
        return max(0.0, self.next_tick - now)


__all__ = ["TimerTicks"]
