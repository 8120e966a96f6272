"""What the bridge and the experiments record through: the `FlightRecorder` protocol, its data types, and the
`NullRecorder` that records nothing.

Implementations: `tiltlink.log.recorder.Recorder` (an MCAP file), `NullRecorder` (``--no-record``) and
`tiltlink.experiments.through_link.MemoryRecorder` (lists in memory). A caller checks ``rec.enabled``
before building what only a log needs.

`WireRecord` (``tiltlink.wire.record``) is one raw link frame, link-neutral: the log package knows no link
library; the links build them. It is recorded on ``/<protocol>/<direction>/<name>``
(``/mavlink/in/ATTITUDE_QUATERNION``); see `tiltlink.log.wire_schema`.

Times: ``t_ns`` is a message's log time [ns] (MCAP log_time and the Foxglove timestamps): Unix wall-clock
time in a real-time flight, the flight clock in lockstep. ``t_flight_ns`` is the flight clock [ns] that the
messages' ``t`` field holds (what replay and review go by); None means the same as ``t_ns``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from types import TracebackType
from typing import Any, Protocol, Self, runtime_checkable

from tiltlink.log.cycle import CycleRecord
from tiltlink.wire.record import WireEvent, WireRecord


@runtime_checkable
class FlightRecorder(Protocol):
    """Where a flight is recorded. ``t_ns``: log time [ns]; ``t_flight_ns``: flight clock [ns] (module doc)."""

    #: False: nothing is recorded, so callers need not build log data (`NullRecorder`)
    enabled: bool

    def event(self, t_ns: int, level: str, text: str) -> None:
        """An event (connect, arm, mode change, failsafe, STATUSTEXT); ``level`` DEBUG, INFO, WARN, ERROR or
        FATAL (ValueError otherwise)."""
        ...

    def cycle(self, cycle: CycleRecord) -> None:
        """One control cycle (what is written: `tiltlink.log.cycle.record_cycle`)."""
        ...

    def log_wire(self, direction: str, t_ns: int, record: WireRecord, t_flight_ns: int | None = None) -> None:
        """One raw link frame; ``direction`` "in" (received) or "out" (sent). ValueError for an unknown
        direction or protocol."""
        ...

    def log_frames(
        self, events: Sequence[WireEvent], log_shift_ns: int, flight_shift_ns: int, at_ns: int | None = None
    ) -> None:
        """A link's drained frames at once (the bridge's path): each ``log_wire`` at log time ``t_ns +
        log_shift_ns`` with the flight clock ``max(0, t_ns + flight_shift_ns)``, or all at ``at_ns`` (both)
        when given; ``t_ns`` is the event's time on the link's clock [ns]."""
        ...

    def flush(self) -> None:
        """Hand everything recorded so far to the OS."""
        ...

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        """A further metadata record (after the ``tiltlink`` one written at the start)."""
        ...

    def close(self) -> None:
        """Finish the recording. Idempotent."""
        ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None: ...


class MessageMirror(Protocol):
    """Where a Recorder also hands every channel and encoded message (the live view,
    `tiltlink.log.live.LiveServer`); called on the control thread, so it must never wait."""

    def add_channel(self, channel_id: int, topic: str, schema_name: str, schema: bytes) -> None: ...

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes) -> None: ...

    def close(self) -> None:
        """Called by `Recorder.close` after the file is finished."""
        ...


class NullRecorder:
    """Records nothing (``--no-record``); ``enabled`` is False. Also accepts `Recorder`'s ``log`` and ``pose``."""

    enabled = False
    path = None
    messages = 0

    def __init__(self, path: str | os.PathLike[str] | None = None, metadata: dict[str, Any] | None = None) -> None:
        pass

    def log(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        """Do nothing."""

    def log_wire(self, direction: str, t_ns: int, record: WireRecord, t_flight_ns: int | None = None) -> None:
        """Do nothing."""

    def log_frames(
        self, events: Sequence[WireEvent], log_shift_ns: int, flight_shift_ns: int, at_ns: int | None = None
    ) -> None:
        """Do nothing."""

    def event(self, t_ns: int, level: str, text: str) -> None:
        """Do nothing."""

    def cycle(self, cycle: CycleRecord) -> None:
        """Do nothing."""

    def pose(
        self,
        t_ns: int,
        p: Sequence[float],
        q: Sequence[float],
        q_d: Sequence[float],
        p_ref: Sequence[float] | None = None,
    ) -> None:
        """Do nothing."""

    def flush(self) -> None:
        """Do nothing."""

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        """Do nothing."""

    def close(self) -> None:
        """Do nothing."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        pass
