"""What keeps a flight log on disk while the control loop is busy or idle: `FlushKeeper`, a background thread.

After ``kill -9`` at most ``flush_interval_s`` of the log is missing (the recorder flushes from its logging
calls, and this thread when the loop is idle, e.g. while it waits for telemetry); after a power cut about
``fsync_interval_s`` more. ``os.fsync`` releases the GIL, so the control thread is not held up by it.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable


class FlushKeeper(threading.Thread):
    """Every ``flush_interval_s`` [s] call ``flush_if_stale()`` (the recorder flushes when the control loop has
    not), and every ``fsync_interval_s`` [s] fsync ``fd`` (0: never). Stops at ``stop()`` or at the first
    OSError / ValueError (the file is gone or closed)."""

    def __init__(
        self, flush_if_stale: Callable[[], None], fd: int, flush_interval_s: float, fsync_interval_s: float
    ) -> None:
        super().__init__(name="tiltlink-recorder", daemon=True)
        self._flush_if_stale = flush_if_stale
        self._fd = fd
        self._flush_interval_s = flush_interval_s
        self._fsync_interval_s = fsync_interval_s
        self._stop_event = threading.Event()

    def run(self) -> None:
        last_sync = time.monotonic()
        tick = min(self._flush_interval_s, self._fsync_interval_s or self._flush_interval_s) / 2.0
        while not self._stop_event.wait(tick):
            try:
                self._flush_if_stale()
                now = time.monotonic()
                if self._fsync_interval_s and now - last_sync >= self._fsync_interval_s:
                    os.fsync(self._fd)
                    last_sync = now
            except (OSError, ValueError):
                return

    def stop(self) -> None:
        self._stop_event.set()
        self.join(timeout=5.0)
