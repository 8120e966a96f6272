"""PX4's parameter protocol over MAVLink, as a client: PARAM_REQUEST_READ by name and PARAM_SET with its echo.

What PX4 does (observed on PX4 SITL, v1.17-dev): PARAM_REQUEST_READ by name is answered with one PARAM_VALUE
(with the index); an unknown name with PARAM_ERROR (error 1, MAV_PARAM_ERROR_DOES_NOT_EXIST); PARAM_SET with a
PARAM_VALUE carrying the new value at once. Integer parameters (param_type INT8..INT32) travel **bytewise**: the
integer's four bytes sit in the float field (PX4 advertises MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
NAV_RCL_ACT = 2 arrives as the float 2.8e-45): the codec is ``tiltlink.wire.params``.

The answers are routed by the connection (``inbox.Connection``: ``param_values`` / ``param_errors`` by name), so
waiting for one never drops telemetry: the client waits through ``tick(timeout)``, the bridge's poll-and-stream
callback (or the link's own ``poll`` when nothing streams).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from typing import Any, NamedTuple

from tiltlink.link.errors import ParamError, ParamMissing
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.params import INT_FORMATS, REAL32, decode_value, encode_value, f32

TRIES = 8
"""Requests per parameter (as the handshake's commands: tiltlink.px4.handshake.HandshakeTiming): a read fails with
probability ~(1 - (1 - L)**2) ** TRIES at a loss L each way; with 3 tries, 40 % loss on telemetry alone lost one
of the 30 connect-time reads in most flights (bench.faults), with 8 under 1 in 1 000 per read."""
TRY_TIMEOUT = 0.5  # [s] per try
WINDOW = 8
"""PARAM_REQUEST_READs in flight at once (``read_many``): a few, so a slow link or PX4's send queue is not flooded."""


class ParamValue(NamedTuple):
    """One parameter as the autopilot reported it: decoded value (int for integer types), MAV_PARAM_TYPE, index."""

    name: str
    value: float | int
    param_type: int
    index: int


def _error_name(error: int) -> str:
    entry = mavlink.enums["MAV_PARAM_ERROR"].get(error)
    why = entry.name.removeprefix("MAV_PARAM_ERROR_") if entry is not None else str(error)
    return f"PARAM_ERROR {why} ({error})"


def _same(a: float | int, b: float | int, param_type: int) -> bool:
    if param_type in INT_FORMATS:
        return int(a) == int(b)
    return f32(float(a)) == f32(float(b))  # equal as the float32 PX4 stores


class ParamClient:
    """Reads and sets parameters of ``conn``'s target system by name; ``tick(timeout)`` is polled while waiting.

    ``tries`` x ``timeout`` [s] per request. Types seen in answers are remembered, so ``write`` sends an integer
    parameter bytewise.
    """

    def __init__(
        self,
        conn: Connection,
        tick: Callable[[float], None] | None = None,
        tries: int = TRIES,
        timeout: float = TRY_TIMEOUT,
    ) -> None:
        self.conn = conn
        self.tick = tick
        self.tries = int(tries)
        self.timeout = float(timeout)
        self.types: dict[str, int] = {}

    def _wait(self, dt: float) -> None:
        (self.tick or self.conn.poll)(dt)

    def _target(self) -> tuple[int, int]:
        conn = self.conn
        return conn.target_system, conn.target_component or conn.heartbeat_component or 1

    def _answer(self, name: str, m: Any) -> ParamValue:
        """A PARAM_VALUE for ``name`` decoded (its type remembered for ``write``)."""
        ptype = int(m.param_type)
        self.types[name] = ptype
        return ParamValue(name, decode_value(float(m.param_value), ptype), ptype, int(m.param_index))

    def _await(self, name: str, send: Callable[[], None], what: str) -> ParamValue:
        conn = self.conn
        for _ in range(self.tries):
            conn.param_values.pop(name, None)
            conn.param_errors.pop(name, None)
            send()
            deadline = time.monotonic() + self.timeout
            while time.monotonic() < deadline:
                self._wait(0.002)
                m = conn.param_values.pop(name, None)
                if m is not None:
                    return self._answer(name, m)
                error = conn.param_errors.pop(name, None)
                if error is not None:
                    raise ParamMissing(f"PX4 answered {what} {name} with {_error_name(error)}")
        total = self.tries * self.timeout
        raise ParamError(
            f"PX4 did not answer {what} {name} after {self.tries} tries ({total:g} s) "
            f"from system {conn.target_system} on {conn.url}"
        )

    def read(self, name: str) -> ParamValue:
        """PARAM_REQUEST_READ by name. Raises ParamMissing (PARAM_ERROR) or ParamError (no answer)."""
        ts, tc = self._target()
        msg = mavlink.MAVLink_param_request_read_message(ts, tc, name.encode("ascii"), -1)
        return self._await(name, lambda: self.conn.send(msg), "PARAM_REQUEST_READ")

    def read_many(self, names: Iterable[str]) -> dict[str, ParamValue]:
        """PARAM_REQUEST_READ of every name, up to ``WINDOW`` requests in flight (one round trip per window,
        not per name: 30 names over a 100 ms link take ~0.3 s instead of ~6 s); unanswered ones are asked again,
        ``tries`` times in all. Raises ParamMissing (a PARAM_ERROR) or ParamError (no answer)."""
        conn = self.conn
        ts, tc = self._target()
        pending = list(dict.fromkeys(names))
        out: dict[str, ParamValue] = {}
        for _ in range(self.tries):
            asked: list[str] = []
            deadline = time.monotonic()
            while pending or asked:
                while pending and len(asked) < WINDOW:  # keep the window full
                    name = pending.pop(0)
                    conn.param_values.pop(name, None)
                    conn.param_errors.pop(name, None)
                    conn.send(mavlink.MAVLink_param_request_read_message(ts, tc, name.encode("ascii"), -1))
                    asked.append(name)
                    deadline = time.monotonic() + self.timeout
                if time.monotonic() >= deadline:
                    break
                self._wait(0.002)
                for name in list(asked):
                    m = conn.param_values.pop(name, None)
                    if m is not None:
                        out[name] = self._answer(name, m)
                        asked.remove(name)
                    elif (error := conn.param_errors.pop(name, None)) is not None:
                        raise ParamMissing(f"PX4 answered PARAM_REQUEST_READ {name} with {_error_name(error)}")
            pending = asked + pending
            if not pending:
                return out
        more = f" (and {len(pending) - 1} more)" if len(pending) > 1 else ""
        raise ParamError(
            f"PX4 did not answer PARAM_REQUEST_READ {pending[0]}{more} after {self.tries} tries "
            f"({self.tries * self.timeout:g} s) from system {conn.target_system} on {conn.url}"
        )

    def get_many(self, names: Iterable[str]) -> dict[str, float | int]:
        """The values of ``names`` (``ParameterService``), read in windows (``read_many``)."""
        return {name: p.value for name, p in self.read_many(names).items()}

    def get(self, name: str) -> float | int:
        """The value of ``name`` (``ParameterService``)."""
        return self.read(name).value

    def set(self, name: str, value: float | int) -> float | int:
        """Set ``name`` and return the echoed value (``ParameterService``)."""
        return self.write(name, value).value

    def write(self, name: str, value: float | int, param_type: int | None = None) -> ParamValue:
        """PARAM_SET ``name`` = ``value`` (type: as PX4 reported it, else REAL32); the echo must carry the same
        value and type, else ParamError."""
        ptype = param_type if param_type is not None else self.types.get(name)
        if ptype is None:
            ptype = self.read(name).param_type
        if ptype == REAL32 and not math.isfinite(float(value)):
            raise ValueError(f"{name}: refusing to set a non-finite value {value!r}")
        ts, tc = self._target()
        msg = mavlink.MAVLink_param_set_message(ts, tc, name.encode("ascii"), encode_value(value, ptype), ptype)
        echo = self._await(name, lambda: self.conn.send(msg), "PARAM_SET")
        if echo.param_type != ptype or not _same(echo.value, value, ptype):
            raise ParamError(
                f"PARAM_SET {name} = {value:g}: PX4 echoed {echo.value:g} (type {echo.param_type}, sent type {ptype})"
            )
        return echo


__all__ = ["ParamClient", "ParamValue"]
