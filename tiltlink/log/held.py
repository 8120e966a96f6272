"""The control cycles a recorder holds to encode and write together: `HeldCycles`.

Why: after the control loop's sleep the first pass through the recording code runs from cold caches, at about
twice the CPU of the passes right after it (measured with ``bench.recorder_bridge``'s cycles and a 0.9 ms sleep
between them: 122-190 us per cycle one by one, 78-100 us in batches of 8). So a recorder holds ``batch`` cycles,
with the link's frames drained among them, and writes them in one go, in call order.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any


class HeldCycles:
    """Items (``(CycleRecord,)`` for a cycle, a drain's arguments for frames) held until the ``batch``-th cycle
    (or 4 x ``batch`` items), then handed in order to ``write_cycle(cycle)`` / ``write_frames(*drain)``.

    The recorder's thread holds and writes; its keeper thread may write items that wait too long (``stale``), so
    holding and writing take one lock. ``batch`` 1 writes every item at once."""

    __slots__ = ("_batch", "_cycles", "_lock", "_write_cycle", "_write_frames", "items", "since_ns")

    def __init__(self, batch: int, write_cycle: Callable[[Any], None], write_frames: Callable[..., None]) -> None:
        self._batch = max(1, int(batch))
        self._write_cycle = write_cycle
        self._write_frames = write_frames
        self._lock = threading.Lock()
        self._cycles = 0
        self.items: list[tuple[Any, ...]] = []  # in call order; empty: nothing held
        self.since_ns = 0  # monotonic [ns] when the oldest held item came

    def hold(self, item: tuple[Any, ...], cycles: int) -> None:
        """Hold ``item`` (``cycles``: 1 for a cycle, 0 for a drain); write all at a full batch."""
        with self._lock:
            items = self.items
            if not items:
                self.since_ns = time.monotonic_ns()
            items.append(item)
            self._cycles += cycles
            batch = self._batch
            full = batch == 1 or self._cycles >= batch or len(items) >= 4 * batch
        if full:
            self.write()

    def write(self) -> None:
        """Write everything held, in order."""
        with self._lock:
            items, self.items, self._cycles = self.items, [], 0
            for item in items:
                if len(item) == 1:
                    self._write_cycle(item[0])
                else:
                    self._write_frames(*item)

    def flush(self) -> None:
        """`write` when anything is held (what a recorder's other writes call first, to keep the order)."""
        if self.items:
            self.write()

    def stale(self, max_age_ns: int) -> bool:
        """Something is held and has waited at least ``max_age_ns`` [ns] (the loop went idle)."""
        return bool(self.items) and time.monotonic_ns() - self.since_ns >= max_age_ns
