"""PX4's uXRCE-DDS time sync from the client's side (``UXRCE_DDS_SYNCT`` = 1), pure: TIMESTAMP about 83 times a
second until 500 samples with a round trip under 10 ms are in, then once a second; the estimated offset (agent
clock - PX4 clock) is added to the timestamps of every published sample, so telemetry arrives in the agent's
clock. The estimate is the mean of the good samples until converged, then a first-order filter (gain 0.1) of
later good ones: PX4's filter differs in detail, not in what the agent sees (a converged, slowly tracked offset).
"""

from __future__ import annotations

from tiltlink.wire.xrce.session_payloads import Time, Timestamp, TimestampReply
from tiltlink.wire.xrce.timesync import client_offset_ns, round_trip_ns

__all__ = ["CONVERGED_SAMPLES", "FAST_PERIOD", "MAX_ROUND_TRIP_NS", "SLOW_PERIOD", "TimeSync"]

FAST_PERIOD = 1.0 / 83.0
"""[s] between TIMESTAMPs until converged."""
SLOW_PERIOD = 1.0
"""[s] between TIMESTAMPs once converged."""
CONVERGED_SAMPLES = 500
MAX_ROUND_TRIP_NS = 10_000_000
_GAIN = 0.1


class TimeSync:
    """Feed :meth:`due` / :meth:`request` from the poll loop and :meth:`on_reply` with every TIMESTAMP_REPLY."""

    def __init__(self, converged_samples: int = CONVERGED_SAMPLES) -> None:
        self.converged_samples = converged_samples
        self.good = 0
        """Samples with a round trip under 10 ms."""
        self.replies = 0
        self.offset_ns = 0
        """Agent clock - PX4 clock [ns] (0 until the first good sample)."""
        self._sum = 0
        self._next = 0.0

    @property
    def converged(self) -> bool:
        return self.good >= self.converged_samples

    def due(self, now: float) -> bool:
        """Whether a TIMESTAMP is due at wall time ``now`` [s]."""
        return now >= self._next

    def request(self, now: float, px4_ns: int) -> Timestamp:
        """The TIMESTAMP to send now (PX4's clock ``px4_ns``); schedules the next one."""
        period = SLOW_PERIOD if self.converged else FAST_PERIOD
        self._next = self._next + period if now - self._next < period else now + period  # no drift
        return Timestamp(Time.from_ns(px4_ns))

    def on_reply(self, reply: TimestampReply, px4_ns: int) -> bool:
        """A reply arrived at PX4 clock ``px4_ns``; True if it was a good sample."""
        self.replies += 1
        if round_trip_ns(reply, px4_ns) >= MAX_ROUND_TRIP_NS:
            return False
        offset = -client_offset_ns(reply, px4_ns)
        self.good += 1
        if self.good <= self.converged_samples:
            self._sum += offset
            self.offset_ns = self._sum // self.good
        else:
            self.offset_ns += round(_GAIN * (offset - self.offset_ns))
        return True

    def to_agent_us(self, px4_us: int) -> int:
        """A PX4 timestamp [us] in the agent's clock (0 stays 0: "not set"; never below 0)."""
        if px4_us == 0:
            return 0
        return max(0, px4_us + self.offset_ns // 1000)
