"""The one place that picks a ``VehicleLink`` implementation for a connection string.

``zenoh:LOCATOR`` is PX4's Zenoh bridge (``ZenohLink``), ``xrce:udp:HOST:PORT`` PX4's uXRCE-DDS bridge with
tiltlink as its agent (``XrceLink``); anything else is MAVLink (``MavlinkLink``; None: the
output mode's default). ``make_link(settings, geometry)`` reads what it needs from ``settings`` (any object with
the attributes of ``tiltlink.bridge.options.BridgeOptions``), so the bridge's options pass straight through
without this layer importing the bridge.
"""

from __future__ import annotations

from typing import Protocol

from tiltlink.control.geometry import Geometry
from tiltlink.link.state import TelemetryLimits
from tiltlink.link.vehicle import VehicleLink


class LinkSettings(Protocol):
    output: str
    connect: str | None
    target_system: int
    target_component: int
    max_rate: float
    lockstep: bool
    max_age: float
    max_position: float
    max_speed: float
    max_body_rate: float
    zenoh_domain: int
    embed_router: bool
    signing_key: bytes | None
    zenoh_config: str | None
    px4_version: str | None
    thrust_hint: bool

    @property
    def control_rate(self) -> float: ...


def make_link(settings: LinkSettings, geometry: Geometry) -> VehicleLink:
    """A new, unopened link to the vehicle at ``settings.connect``."""
    s = settings
    limits = TelemetryLimits(s.max_position, s.max_speed, s.max_body_rate)
    if s.connect is not None and s.connect.startswith("xrce:"):
        from tiltlink.link.xrce.vehicle import XrceLink

        return XrceLink(
            s.output,
            geometry,
            s.connect,
            target_system=s.target_system,
            max_rate=s.max_rate,
            max_age=s.max_age,
            limits=limits,
            control_rate=s.control_rate,
            px4_version=s.px4_version,
            thrust_hint=s.thrust_hint,
        )
    if s.connect is not None and s.connect.startswith("zenoh:"):
        from tiltlink.link.zenoh.vehicle import ZenohLink

        return ZenohLink(
            s.output,
            geometry,
            s.connect,
            target_system=s.target_system,
            domain=s.zenoh_domain,
            max_rate=s.max_rate,
            max_age=s.max_age,
            limits=limits,
            embed_router=s.embed_router,
            control_rate=s.control_rate,
            lockstep=s.lockstep,
            config_file=s.zenoh_config,
            thrust_hint=s.thrust_hint,
        )
    from tiltlink.link.mavlink.vehicle import MavlinkLink

    return MavlinkLink(
        s.output,
        geometry,
        s.connect,
        target_system=s.target_system,
        target_component=s.target_component,
        max_rate=s.max_rate,
        lockstep=s.lockstep,
        max_age=s.max_age,
        limits=limits,
        signing_key=s.signing_key,
    )


__all__ = ["LinkSettings", "make_link"]
