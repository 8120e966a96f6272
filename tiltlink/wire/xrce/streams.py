"""Pure state of DDS-XRCE streams, one object per stream and direction (no clock, no sockets; the caller stamps and
sends what these return, and decides when a HEARTBEAT is due).

- ``ReliableOutput``: keeps every sent message until the peer's ACKNACK acknowledges it, hands back the ones a
  NACK bitmap asks for again, and says what a HEARTBEAT should announce.
- ``ReliableInput``: delivers messages in sequence order exactly once, holds out-of-order ones within its window,
  and says what the ACKNACK should contain.
- ``BestEffortInput``: drops what is not newer than the last accepted (PX4 does the same to the agent's DATA).
- ``BestEffortOutput``: the next sequence number.

Sequence numbers are 16-bit serial numbers (``seqnum``); a fresh stream's last handled number is 65535, so 0 is
expected first. The NACK bitmap covers 16 messages, so windows are at most 16 ahead for the bitmap to reach.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.seqnum import SEQ_BEFORE_FIRST, SEQ_HALF, seq_add, seq_distance, seq_lt, seq_sub

T = TypeVar("T")
NACK_BITS = 16


class ReliableOutput(Generic[T]):
    """``window``: how many unacknowledged messages may be in flight (PX4's own history is 4 slots)."""

    __slots__ = ("history", "last_acked", "next_seq", "stale_acks", "window")

    def __init__(self, window: int = 16, first_seq: int = 0) -> None:
        if not 1 <= window < SEQ_HALF:
            raise ValueError(f"window {window} out of range")
        self.window = window
        self.next_seq = first_seq
        self.last_acked = seq_sub(first_seq, 1)
        self.history: dict[int, T] = {}
        self.stale_acks = 0  # ACKNACKs acknowledging numbers never sent (ignored)

    @property
    def in_flight(self) -> int:
        return seq_distance(self.last_acked, seq_sub(self.next_seq, 1))

    @property
    def full(self) -> bool:
        return self.in_flight >= self.window

    def push(self, make: Callable[[int], T]) -> T:
        """Build the next message with its sequence number (``make(seq)``), keep it for retransmission, return it.
        ``XrceError`` if the window is full (the peer has not acknowledged ``window`` messages)."""
        if self.full:
            raise XrceError(f"reliable output window full: {self.in_flight} messages unacknowledged")
        seq = self.next_seq
        message = make(seq)
        self.history[seq] = message
        self.next_seq = seq_add(seq, 1)
        return message

    def on_acknack(self, first_unacked: int, nack_bitmap: int) -> list[T]:
        """Forget everything before ``first_unacked``; return the kept messages the bitmap asks for, in order."""
        acked = seq_distance(self.last_acked, seq_sub(first_unacked, 1))
        if acked > self.in_flight:
            if acked < SEQ_HALF:  # ahead of what was sent: garbage; behind (>= half) is merely an old ACKNACK
                self.stale_acks += 1
        else:
            for _ in range(acked):
                self.last_acked = seq_add(self.last_acked, 1)
                self.history.pop(self.last_acked, None)
        resend: list[T] = []
        for i in range(NACK_BITS):
            if nack_bitmap & (1 << i):
                message = self.history.get(seq_add(first_unacked, i))
                if message is not None:
                    resend.append(message)
        return resend

    def heartbeat(self) -> tuple[int, int] | None:
        """(first, last) unacknowledged sequence numbers for a HEARTBEAT, or None when all are acknowledged."""
        if self.in_flight == 0:
            return None
        return seq_add(self.last_acked, 1), seq_sub(self.next_seq, 1)

    def unacknowledged(self) -> list[T]:
        return [self.history[seq_add(self.last_acked, i + 1)] for i in range(self.in_flight)]


class ReliableInput(Generic[T]):
    """``window``: how far ahead of the next expected message an out-of-order one is kept."""

    __slots__ = ("duplicates", "last_announced", "last_handled", "out_of_window", "pending", "window")

    def __init__(self, window: int = NACK_BITS, last_handled: int = SEQ_BEFORE_FIRST) -> None:
        if not 1 <= window < SEQ_HALF:
            raise ValueError(f"window {window} out of range")
        self.window = window
        self.last_handled = last_handled
        self.last_announced = last_handled
        self.pending: dict[int, T] = {}
        self.duplicates = 0  # already delivered or already held
        self.out_of_window = 0  # too far ahead to hold

    @property
    def expected(self) -> int:
        return seq_add(self.last_handled, 1)

    def receive(self, seq: int, message: T) -> list[T]:
        """The messages now deliverable in order (``message`` and any held ones it unblocks), possibly none."""
        ahead = seq_distance(self.last_handled, seq)
        if ahead == 0 or ahead >= SEQ_HALF:
            self.duplicates += 1
            return []
        if ahead > self.window:
            self.out_of_window += 1
            return []
        if seq_lt(self.last_announced, seq):
            self.last_announced = seq
        if seq in self.pending:
            self.duplicates += 1
            return []
        self.pending[seq] = message
        return self._drain()

    def on_heartbeat(self, first_unacked: int, last_unacked: int) -> list[T]:
        """Note what the sender has sent. If it no longer holds messages we still wait for (``first_unacked`` past
        the expected one), give up on them and return what that unblocks."""
        if seq_lt(self.last_announced, last_unacked) and seq_distance(self.last_handled, last_unacked) < SEQ_HALF:
            self.last_announced = last_unacked
        skipped = seq_distance(self.expected, first_unacked)
        if 0 < skipped < SEQ_HALF and seq_distance(self.last_handled, last_unacked) < SEQ_HALF:
            self.last_handled = seq_sub(first_unacked, 1)
            self.pending = {s: m for s, m in self.pending.items() if 0 < seq_distance(self.last_handled, s) < SEQ_HALF}
            return self._drain()
        return []

    def acknack(self) -> tuple[int, int]:
        """(first_unacked, nack_bitmap) for the ACKNACK: bit i asks for ``first_unacked + i``."""
        first = self.expected
        missing = min(NACK_BITS, seq_distance(self.last_handled, self.last_announced))
        if missing >= SEQ_HALF:
            missing = 0
        bitmap = 0
        for i in range(missing):
            if seq_add(first, i) not in self.pending:
                bitmap |= 1 << i
        return first, bitmap

    @property
    def up_to_date(self) -> bool:
        return self.last_announced == self.last_handled

    def _drain(self) -> list[T]:
        out: list[T] = []
        while self.expected in self.pending:
            out.append(self.pending.pop(self.expected))
            self.last_handled = self.expected
        if seq_lt(self.last_announced, self.last_handled):
            self.last_announced = self.last_handled
        return out


class BestEffortInput:
    """Accepts a message only if newer than the last accepted. ``adopt_first``: take the first message whatever its
    number (a peer whose stream does not start at 0)."""

    __slots__ = ("adopt_first", "last", "stale")

    def __init__(self, adopt_first: bool = False) -> None:
        self.last: int | None = None if adopt_first else SEQ_BEFORE_FIRST
        self.adopt_first = adopt_first
        self.stale = 0

    def accept(self, seq: int) -> bool:
        if self.last is None or seq_lt(self.last, seq):
            self.last = seq
            return True
        self.stale += 1
        return False


class BestEffortOutput:
    __slots__ = ("next_seq",)

    def __init__(self, first_seq: int = 0) -> None:
        self.next_seq = first_seq

    def take(self) -> int:
        seq = self.next_seq
        self.next_seq = seq_add(seq, 1)
        return seq
