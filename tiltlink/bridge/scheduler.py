"""When the bridge runs a control cycle: on each telemetry step (lockstep, event-driven) or on a timer tick.

Pure (the caller passes ``now`` [s, monotonic]). ``TimerTicks`` keeps a fixed-period schedule; a tick more than
one period behind resynchronizes (and is flagged ``late``) instead of bursting to catch up.
"""

from __future__ import annotations


class TimerTicks:
    """A fixed-period schedule: ``due(now)`` is True once per ``period`` [s]."""

    __slots__ = ("late", "next_tick", "period")

    def __init__(self, period: float) -> None:
        self.period = float(period)
        self.next_tick = 0.0  # 0: not started; the first call is due at once
        self.late = False  # the last due tick was more than one period behind the schedule

    def due(self, now: float) -> bool:
        if now < self.next_tick:
            return False
        if self.next_tick and now - self.next_tick > self.period:
            self.late = True  # more than one period behind the schedule: resynchronize
            self.next_tick = now + self.period
        else:
            self.late = False
            self.next_tick = (self.next_tick or now) + self.period
        return True

    def wait(self, now: float, cap: float = 0.002) -> float:
        """How long [s] to sleep for telemetry before the next tick is due (at most ``cap``)."""
        return min(cap, max(0.0, self.next_tick - now))


__all__ = ["TimerTicks"]
