"""Placeholder of the recorder interface (replaced by the log package's own definition)."""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol


class WireRecord(NamedTuple):
    protocol: str
    msgid: int
    name: str
    sysid: int
    compid: int
    raw: bytes
    fields: dict[str, Any]


class FlightRecorder(Protocol):
    enabled: bool

    def event(self, t_ns: int, level: str, text: str) -> None: ...

    def cycle(self, t_ns: int, state: Any, ref: Any, out: Any, phase: str, cmds: Any, timing: Any) -> None: ...

    def log_wire(self, direction: str, t_ns: int, record: WireRecord) -> None: ...

    def flush(self) -> None: ...

    def close(self) -> None: ...
