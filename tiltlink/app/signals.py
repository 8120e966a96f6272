"""The one place where tiltlink installs signal handlers (main thread only).

- ``exit_on_sigterm()``: for the whole process, SIGTERM raises SystemExit(143) like Ctrl-C raises
  KeyboardInterrupt, so ``with Recorder(...)`` blocks and ``finally`` clauses run and the log is finished.
- ``landing_on_signals(bridge)``: while a flight runs, SIGINT and SIGTERM ask the bridge to land where the
  vehicle is and disarm (a supervisor stopping the process must not drop a flying vehicle into failsafe); a
  second signal stops streaming at once. The previous handlers come back afterwards.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol


class Interruptible(Protocol):
    def interrupt(self, what: str = ...) -> None: ...


def _raise_system_exit(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def exit_on_sigterm() -> None:
    """SIGTERM raises SystemExit(128 + 15) in the main thread (no-op elsewhere)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_system_exit)


@contextmanager
def landing_on_signals(bridge: Interruptible) -> Iterator[None]:
    """SIGINT / SIGTERM call ``bridge.interrupt(name)`` while the block runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        bridge.interrupt("SIGTERM" if signum == signal.SIGTERM else "Ctrl-C")

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)


__all__ = ["exit_on_sigterm", "landing_on_signals"]
