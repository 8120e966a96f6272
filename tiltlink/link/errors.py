"""What can go wrong on a vehicle link, as exceptions with one message that says what happened and what to do.

Link-neutral: the MAVLink link and any other link raise these, and the bridge maps each to an exit code.
"""

from __future__ import annotations


class LinkError(RuntimeError):
    """A connection problem with a message that says what happened and what to do."""


class BadAddress(LinkError):
    """The connection string names an address that cannot be used (unknown host, ...): a usage error."""


class HeartbeatTimeout(LinkError):
    """No sign of the vehicle (heartbeat, or any message from a simulator) within the timeout."""


class PeerLost(LinkError):
    """The vehicle stopped giving proof of life."""


class CommandTimeout(LinkError):
    """A command got no acknowledgement."""


class ParamError(LinkError):
    """A parameter could not be read or set (no answer, unknown name, echo not the value sent)."""


class ParamMissing(ParamError):
    """The autopilot answered that it has no parameter of that name (PARAM_ERROR, or no such name)."""


class OffboardError(RuntimeError):
    """A handshake step failed; ``result`` names it (NO_SETPOINT_SET, COMMAND_DENIED, TIMEOUT, ...), MAVSDK style."""

    def __init__(self, result: str, message: str) -> None:
        super().__init__(message)
        self.result = result


__all__ = [
    "BadAddress",
    "CommandTimeout",
    "HeartbeatTimeout",
    "LinkError",
    "OffboardError",
    "ParamError",
    "ParamMissing",
    "PeerLost",
]
