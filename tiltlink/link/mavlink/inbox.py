"""``Connection``: the MAVLink conversation with one vehicle, above the transport.

The transport (``transport.Link``) only frames, filters (signing gate, target system, address lock) and delivers
messages. Here each delivered message is handled once, in one loop: telemetry messages go to the ``Telemetry``
(the unpacked fast path for ``RawMessage``), and decoded ones are routed by id into what the vehicle said:

- ``heartbeat`` / ``heartbeats``: the newest HEARTBEAT of the tracked component (the one the transport locked
  onto: a camera or gimbal of the same system must not look like the autopilot changing mode) and their count;
- ``landed_state``: EXTENDED_SYS_STATE.landed_state (the land detector);
- ``acks``: command id -> MAV_RESULT of its newest COMMAND_ACK;
- ``param_values`` / ``param_errors``: PARAM_VALUE / PARAM_ERROR by name (``params.ParamClient`` reads them);
- ``statustexts``: (MAV_SEVERITY, text) as received.

It also runs the exchanges that wait for an answer: ``wait_heartbeat`` and ``command_long`` (COMMAND_LONG until its
COMMAND_ACK), waiting through the caller's ``tick`` so the set-point stream goes on.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from itertools import repeat
from typing import Any

from tiltlink.link.errors import CommandTimeout, HeartbeatTimeout
from tiltlink.link.mavlink.telemetry import Telemetry
from tiltlink.link.mavlink.transport import HEARTBEAT_ID, Link
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.mavlink_framing import RawMessage
from tiltlink.wire.signing import Signing

COMMAND_ACK_ID = mavlink.MAVLINK_MSG_ID_COMMAND_ACK
PARAM_VALUE_ID = mavlink.MAVLINK_MSG_ID_PARAM_VALUE
PARAM_ERROR_ID = mavlink.MAVLINK_MSG_ID_PARAM_ERROR
EXTENDED_SYS_STATE_ID = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE
STATUSTEXT_ID = mavlink.MAVLINK_MSG_ID_STATUSTEXT
#: the messages ``Connection`` routes (``poll``); with the telemetry's (``telemetry.RAW_IDS``) all the bridge reads
ROUTED_IDS = frozenset(
    (HEARTBEAT_ID, EXTENDED_SYS_STATE_ID, COMMAND_ACK_ID, PARAM_VALUE_ID, PARAM_ERROR_ID, STATUSTEXT_ID)
)


class Connection:
    """One vehicle over ``transport``; ``telemetry`` (optional) takes every message's state.

    ``poll(timeout)`` returns the messages the transport delivered, after routing them.
    """

    def __init__(self, transport: Link, telemetry: Telemetry | None = None) -> None:
        self.transport = transport
        self.telemetry = telemetry
        self.heartbeat: Any = None
        self.heartbeats = 0
        self.landed_state: int | None = None
        self.statustexts: list[tuple[int, str]] = []
        self.acks: dict[int, int] = {}
        self.param_values: dict[str, Any] = {}
        self.param_errors: dict[str, int] = {}
        self._routes: dict[int, Callable[[Any], None]] = {
            HEARTBEAT_ID: self._on_heartbeat,
            EXTENDED_SYS_STATE_ID: self._on_extended_sys_state,
            COMMAND_ACK_ID: self._on_ack,
            PARAM_VALUE_ID: self._on_param_value,
            PARAM_ERROR_ID: self._on_param_error,
            STATUSTEXT_ID: self._on_statustext,
        }

    @classmethod
    def to(cls, url: str, target_system: int = 1, target_component: int = 0) -> Connection:
        """A connection without telemetry to ``url`` (tools: parameter restore, tests)."""
        return cls(Link(url, target_system, target_component))

    # -- the transport's part ------------------------------------------------------------------------------
    @property
    def url(self) -> str:
        return self.transport.url

    @property
    def target_system(self) -> int:
        return self.transport.target_system

    @property
    def target_component(self) -> int:
        return self.transport.target_component

    @property
    def heartbeat_component(self) -> int | None:
        return self.transport.heartbeat_component

    def open(self, timeout: float = 5.0) -> None:
        self.transport.open(timeout)

    def close(self) -> None:
        self.transport.close()

    def send(self, msg: Any) -> bytes:
        return self.transport.send(msg)

    def heartbeat_age(self, now: float | None = None) -> float:
        return self.transport.heartbeat_age(now)

    # -- routing -------------------------------------------------------------------------------------------
    def poll(self, timeout: float = 0.0) -> list[Any]:
        """The messages now pending (``transport.Link.poll``), each routed once (module doc)."""
        msgs = self.transport.poll(timeout)
        return self._route(msgs, repeat(time.monotonic())) if msgs else msgs

    def drain(self) -> list[Any]:
        """UDP: the messages of every datagram pending now (``transport.Link.drain``), each routed once and its
        telemetry taken with the time it arrived, in arrival order."""
        arrivals: list[float] = []
        msgs = self.transport.drain(arrivals)
        return self._route(msgs, arrivals) if msgs else msgs

    def _route(self, msgs: list[Any], arrivals: Iterable[float]) -> list[Any]:
        """Route each of ``msgs`` (decoded ones by message id) and give it to the telemetry with its arrival."""
        routes = self._routes
        tel = self.telemetry
        if tel is None:
            for m in msgs:
                if type(m) is not RawMessage and (route := routes.get(m.get_msgId())) is not None:
                    route(m)
            return msgs
        raw, decoded = tel.update_raw, tel.update_message
        for m, t in zip(msgs, arrivals):  # noqa: B905 (poll's arrivals: one time repeated)
            if type(m) is RawMessage:
                raw(m.msg_id, m.values, t)
            else:
                if (route := routes.get(m.get_msgId())) is not None:
                    route(m)
                decoded(m, t)
        return msgs

    def _on_heartbeat(self, m: Any) -> None:
        if m.get_srcComponent() == self.transport.heartbeat_component:
            self.heartbeat = m
            self.heartbeats += 1

    def _on_extended_sys_state(self, m: Any) -> None:
        self.landed_state = int(m.landed_state)

    def _on_ack(self, m: Any) -> None:
        self.acks[int(m.command)] = int(m.result)

    def _on_param_value(self, m: Any) -> None:
        self.param_values[str(m.param_id)] = m

    def _on_param_error(self, m: Any) -> None:
        self.param_errors[str(m.param_id)] = int(m.error)

    def _on_statustext(self, m: Any) -> None:
        text = m.text.decode("utf-8", "replace") if isinstance(m.text, bytes) else str(m.text)
        self.statustexts.append((int(m.severity), text.rstrip("\x00")))

    # -- exchanges -----------------------------------------------------------------------------------------
    def wait_heartbeat(self, timeout: float, hello_period: float = 0.5) -> Any:
        """Wait for the target's HEARTBEAT; sends ours every ``hello_period`` [s] so UDP peers learn us.

        Raises HeartbeatTimeout naming the address when none comes within ``timeout`` [s].
        """
        tr = self.transport
        deadline = time.monotonic() + timeout
        next_hello = 0.0
        while True:
            now = time.monotonic()
            if now >= next_hello:
                tr.send_heartbeat()
                next_hello = now + hello_period
            for m in self.poll(min(0.05, max(0.0, deadline - now))):
                if (m.get_msgId() == HEARTBEAT_ID and m is self.heartbeat) or tr.any_message_is_alive:
                    return m  # the vehicle's heartbeat (not a camera's), or any message from a simulator
            if time.monotonic() >= deadline:
                raise HeartbeatTimeout(self._no_heartbeat(timeout))

    def _no_heartbeat(self, timeout: float) -> str:
        tr = self.transport
        sg: Signing | None = tr.signing
        if sg is not None and sg.rejected_total():
            why = ", ".join(f"{k} {v}" for k, v in sg.rejected.items() if v)
            return (
                f"no signed heartbeat accepted from system {tr.target_system} on {tr.url} within {timeout:g} s "
                f"({sg.rejected_total()} frames rejected: {why}): wrong --signing-key, or the autopilot does not sign?"
            )
        others = ""
        if tr.ignored_from:
            ids = ", ".join(f"{s}/{c}" for s, c in sorted(tr.ignored_from))
            others = f" (messages did arrive from system/component {ids}: check --target-system)"
        return (
            f"no {'message' if tr.any_message_is_alive else 'heartbeat'} from system {tr.target_system} on "
            f"{tr.url} within {timeout:g} s{others}. Is the autopilot/simulator running and sending to this address?"
        )

    def command_long(
        self,
        command: int,
        params: Iterable[float] = (),
        timeout: float = 1.0,
        retries: int = 3,
        tick: Callable[[float], None] | None = None,
    ) -> int:
        """Send COMMAND_LONG and return the COMMAND_ACK result (MAV_RESULT) for it.

        ``tick(timeout)`` is called instead of a plain ``poll`` while waiting, so the caller can keep streaming
        setpoints and tracking telemetry (it must poll this connection). Raises CommandTimeout after ``retries``
        unanswered tries.
        """
        p = [float(x) for x in params] + [0.0] * 7
        ts = self.transport.target_system
        target_comp = self.transport.target_component or 1
        wait = tick if tick is not None else self.poll
        for attempt in range(retries):
            self.acks.pop(command, None)
            self.send(
                mavlink.MAVLink_command_long_message(
                    ts, target_comp, command, attempt, p[0], p[1], p[2], p[3], p[4], p[5], p[6]
                )
            )
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                wait(0.002)
                result = self.acks.pop(command, None)
                if result is not None and result != mavlink.MAV_RESULT_IN_PROGRESS:
                    return result
        name = mavlink.enums["MAV_CMD"][command].name if command in mavlink.enums["MAV_CMD"] else str(command)
        raise CommandTimeout(
            f"{name} got no COMMAND_ACK from system {ts} on {self.url} after {retries} tries of {timeout:g} s"
        )

    def request_interval(self, msg_id: int, rate_hz: float, tick: Callable[[float], None] | None = None) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL for ``msg_id`` at ``rate_hz`` [Hz]; returns the MAV_RESULT."""
        interval_us = 1e6 / rate_hz if rate_hz > 0 else -1.0
        return self.command_long(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, interval_us), timeout=0.5, retries=2, tick=tick
        )


__all__ = ["ROUTED_IDS", "Connection"]
