"""`WireTap`: the frames a link received and sent, queued for the flight log, flowing one way (link -> log).

While a link records, it adds each frame as it goes over the wire: the undecoded item (a pymavlink message, a
``RawMessage``, a Zenoh ``(topic, payload)``) and the monotonic time [ns]; nothing else happens on the hot path.
The bridge drains the queue after the set point is out: only then are the frames decoded into ``WireRecord``s.
The queue is bounded (``limit`` frames): past it frames are counted in ``dropped``, never blocking the link.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from tiltlink.wire.record import WireEvent, WireRecord

#: frames queued at most between two drains; the bridge drains every poll, so this is seconds of a busy link
WIRE_QUEUE_LIMIT = 1 << 16


class WireTap:
    """Queue of a link's frames; ``decode(item)`` turns one queued item into its ``WireRecord`` at ``drain``."""

    __slots__ = ("_decode", "_pending", "dropped", "limit")

    def __init__(self, decode: Callable[[object], WireRecord], limit: int = WIRE_QUEUE_LIMIT) -> None:
        self._decode = decode
        self._pending: list[tuple[str, int, object]] = []
        self.limit = int(limit)
        self.dropped = 0  # frames not queued because the queue was full

    def add(self, direction: str, item: object) -> None:
        """Queue one frame ("in" or "out") at the current monotonic time."""
        pending = self._pending
        if len(pending) >= self.limit:
            self.dropped += 1
            return
        pending.append((direction, time.monotonic_ns(), item))

    def drain(self) -> list[WireEvent]:
        """The queued frames, decoded, oldest first; the queue is empty afterwards."""
        pending = self._pending
        if not pending:
            return []
        self._pending = []
        decode, new = self._decode, tuple.__new__  # (the NamedTuple's own constructor: a Python call per frame)
        return [new(WireEvent, (direction, t_ns, decode(item))) for direction, t_ns, item in pending]


class TapRecording:
    """``WireSource`` (``tiltlink.link.vehicle``) for a link that keeps its tap in ``self.tap`` (None until the
    bridge asks it to record) and decodes a queued item with ``self.wire_record``."""

    tap: WireTap | None

    def wire_record(self, item: object) -> WireRecord:
        raise NotImplementedError

    def record_wire(self) -> None:
        if self.tap is None:
            self.tap = WireTap(self.wire_record)

    def drain_records(self) -> list[WireEvent]:
        return self.tap.drain() if self.tap is not None else []

    @property
    def wire_dropped(self) -> int:
        return self.tap.dropped if self.tap is not None else 0


__all__ = ["WIRE_QUEUE_LIMIT", "TapRecording", "WireTap"]
