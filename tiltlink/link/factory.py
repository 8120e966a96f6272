"""The one place that picks a ``VehicleLink`` implementation for a connection string.

``make_link(settings, geometry)`` reads what it needs from ``settings`` (any object with the attributes of
``tiltlink.bridge.options.BridgeOptions``: output, connect, target_system, target_component, max_rate,
lockstep, max_age), so the bridge's options pass straight through without this layer importing the bridge.
"""

from __future__ import annotations

from typing import Protocol

from tiltlink.control.geometry import Geometry
from tiltlink.link.vehicle import VehicleLink


class LinkSettings(Protocol):
    output: str
    connect: str | None
    target_system: int
    target_component: int
    max_rate: float
    lockstep: bool
    max_age: float


def make_link(settings: LinkSettings, geometry: Geometry) -> VehicleLink:
    """A new, unopened link to the vehicle at ``settings.connect`` (MAVLink; the output mode's default when None)."""
    from tiltlink.link.mavlink.vehicle import MavlinkLink

    s = settings
    return MavlinkLink(
        s.output,
        geometry,
        s.connect,
        target_system=s.target_system,
        target_component=s.target_component,
        max_rate=s.max_rate,
        lockstep=s.lockstep,
        max_age=s.max_age,
    )


__all__ = ["LinkSettings", "make_link"]
