"""When PX4's client pings the agent inside its session, and when it gives up, pure (times in, verdicts out).

While the agent sends no DATA for a second, PX4 pings about once a second and waits up to 1 s for the answer
(its loop blocks meanwhile, so telemetry is held); after four unanswered pings (about 6 s of silence) it logs
"No ping response, disconnecting", deletes its session and pings out of session again.
"""

from __future__ import annotations

from enum import Enum

__all__ = ["IDLE_BEFORE_PING", "PINGS_MISSED", "PING_GAP", "PING_TIMEOUT", "Liveness", "Verdict"]

IDLE_BEFORE_PING = 1.0
"""[s] without DATA from the agent before an in-session ping."""
PING_TIMEOUT = 1.0
"""[s] a ping waits for its answer."""
PING_GAP = 0.25
"""[s] from an unanswered ping to the next."""
PINGS_MISSED = 4
"""Unanswered pings in a row that end the session."""


class Verdict(Enum):
    NOTHING = "nothing"
    PING = "ping"
    DISCONNECT = "disconnect"


class Liveness:
    def __init__(self, now: float) -> None:
        self.last_data = now
        self.deadline: float | None = None
        """When the waiting ping times out (None: no ping waits)."""
        self.missed = 0
        self._next = now

    @property
    def waiting(self) -> bool:
        return self.deadline is not None

    def data(self, now: float) -> None:
        """DATA from the agent arrived."""
        self.last_data = now

    def answered(self, now: float) -> None:
        self.deadline, self.missed = None, 0
        self._next = now + IDLE_BEFORE_PING

    def poll(self, now: float) -> Verdict:
        if self.deadline is not None and now >= self.deadline:
            self.deadline = None
            self.missed += 1
            self._next = now + PING_GAP
            if self.missed >= PINGS_MISSED:
                return Verdict.DISCONNECT
        if self.deadline is None and now - self.last_data >= IDLE_BEFORE_PING and now >= self._next:
            self.deadline = now + PING_TIMEOUT
            return Verdict.PING
        return Verdict.NOTHING
