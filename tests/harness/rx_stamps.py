"""Before a test times kernel receive stamps: make sure the kernel is stamping."""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["once_stamping_is_on"]


def once_stamping_is_on(send: Callable[[], object], drain: Callable[[], object]) -> None:
    """Send one datagram, pause, drain it. When no socket on the machine had receive stamps on, Linux switches
    stamping on in deferred work (``net_enable_timestamp``), and a datagram queued before that has run is stamped
    when it is read: the first datagram was, 151 ms late, in 5 of 27 runs. After this the datagrams are stamped."""
    send()
    time.sleep(0.01)
    drain()
