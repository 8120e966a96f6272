"""The MAVLink vehicle link: framing (the one place of pymavlink's global choices), transport, telemetry,
set-point encoding and PX4's offboard handshake."""

from tiltlink.link.mavlink.vehicle import DEFAULT_CONNECT, MavlinkLink

__all__ = ["DEFAULT_CONNECT", "MavlinkLink"]
