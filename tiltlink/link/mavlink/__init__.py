"""The MAVLink vehicle link: framing (the one place of pymavlink's global choices), transport, telemetry,
set-point encoding and the command channel of PX4's handshake (``tiltlink.px4.handshake``)."""

from tiltlink.link.mavlink.vehicle import DEFAULT_CONNECT, MavlinkLink

__all__ = ["DEFAULT_CONNECT", "MavlinkLink"]
