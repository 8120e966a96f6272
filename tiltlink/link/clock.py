"""The autopilot's clock against ours, from request/answer time stamps (MAVLink TIMESYNC; NTP's idea).

We send our time ``t_sent``; the autopilot answers with its own time ``t_peer`` and echoes ours; the answer
arrives at ``t_recv``. Assuming the two one-way delays are equal, the autopilot's ``t_peer`` happened at our
``(t_sent + t_recv) / 2``, so ``offset = (t_sent + t_recv) / 2 - t_peer`` maps a sample time of the autopilot to
our clock: ``t_ours = t_peer + offset``. A sample's age is then ``now - (t_sample + offset)``: a delay of the
link shows up in it, which the arrival time alone never shows.

With unequal delays the offset is off by half their difference, so the age measured is the round-trip time / 2
whatever the split: a delay only on the way down (telemetry) shows as half of it.

The estimate is the median of the last ``WINDOW`` = 3 samples (one outlier, e.g. an answer delayed by a busy
machine, does not move it; a real step of the peer's clock is followed after two samples). Pure: times come in
as arguments, [s] on both clocks.
"""

from __future__ import annotations

import math
from collections import deque

__all__ = ["ClockOffset"]


class ClockOffset:
    """The filtered offset [s] (our clock minus the peer's), or None before the first answer."""

    WINDOW = 3
    #: requests remembered for their answers (older ones are forgotten; an answer to none of them is ignored)
    PENDING = 8

    def __init__(self) -> None:
        self.samples: deque[tuple[float, float]] = deque(maxlen=self.WINDOW)  # (offset, round trip) [s]
        self.offset: float | None = None
        self.rtt = math.nan  # round-trip time of the newest sample [s]
        self.pending: deque[int] = deque(maxlen=self.PENDING)  # our request stamps [ns] not yet answered
        self.answers = 0
        self.ignored = 0  # answers to no request of ours (duplicates, another client's, forged)

    def request(self, t_sent_ns: int) -> None:
        """We sent a request stamped ``t_sent_ns`` [ns of our clock]."""
        self.pending.append(int(t_sent_ns))

    def answer(self, t_sent_ns: int, t_peer_ns: int, t_recv: float) -> bool:
        """An answer echoing ``t_sent_ns`` with the peer's ``t_peer_ns`` [ns] arrived at ``t_recv`` [s, ours];
        False (and not used) when it answers no pending request of ours or is not plausible."""
        if t_sent_ns not in self.pending:
            self.ignored += 1
            return False
        self.pending.remove(t_sent_ns)
        t_sent = t_sent_ns * 1e-9
        rtt = t_recv - t_sent
        if not (0.0 <= rtt < 10.0) or t_peer_ns <= 0:
            self.ignored += 1
            return False
        self.answers += 1
        self.rtt = rtt
        self.samples.append(((t_sent + t_recv) * 0.5 - t_peer_ns * 1e-9, rtt))
        s = self.samples
        if len(s) == 2:
            self.offset = min(s, key=lambda x: x[1])[0]  # the more precise of two (the shorter round trip)
        else:
            self.offset = sorted(x[0] for x in s)[len(s) // 2]
        return True
