"""The one place that picks a ``VehicleLink`` implementation for a connection string.

``zenoh:LOCATOR`` is PX4's Zenoh bridge (``ZenohLink``), ``xrce:udp:HOST:PORT`` PX4's uXRCE-DDS bridge with
tiltlink as its agent (``XrceLink``); anything else is MAVLink (``MavlinkLink``; None: the
output mode's default; ``serial:PATH[:BAUD][:crtscts]`` a UART, as is ``xrce:serial:...``). Over a serial port
the link's bandwidth is budgeted first (``tiltlink.link.serial_budget``): a configuration that cannot fit is
refused here with the rate that would, and one that fits says its share at connect (``connect_note``).
``make_link(settings, geometry)`` reads what it needs from ``settings`` (any object with
the attributes of ``tiltlink.bridge.options.BridgeOptions``), so the bridge's options pass straight through
without this layer importing the bridge.
"""

from __future__ import annotations

from typing import Protocol

from tiltlink.control.geometry import Geometry
from tiltlink.link.errors import BadAddress
from tiltlink.link.serial_budget import Budget, mavlink_budget, xrce_budget
from tiltlink.link.serial_port import SerialEndpoint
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
    max_position_age: float
    max_position: float
    max_speed: float
    max_body_rate: float
    zenoh_domain: int
    embed_router: bool
    signing_key: bytes | None
    zenoh_config: str | None
    px4_version: str | None
    thrust_hint: bool
    telemetry_rate: float | None

    @property
    def control_rate(self) -> float: ...


def make_link(settings: LinkSettings, geometry: Geometry) -> VehicleLink:
    """A new, unopened link to the vehicle at ``settings.connect``."""
    s = settings
    limits = TelemetryLimits(s.max_position, s.max_speed, s.max_body_rate)
    if s.connect is not None and s.connect.startswith("xrce:"):
        from tiltlink.link.xrce.vehicle import XrceLink

        xrce = XrceLink(
            s.output,
            geometry,
            s.connect,
            target_system=s.target_system,
            max_rate=s.max_rate,
            max_age=s.max_age,
            max_position_age=s.max_position_age,
            limits=limits,
            control_rate=s.control_rate,
            px4_version=s.px4_version,
            thrust_hint=s.thrust_hint,
        )
        budget = xrce_serial_budget(s, xrce.setpoint_topics, xrce.ocm_every)
        return _budgeted(xrce, budget, "PX4's fixed uXRCE-DDS publications")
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
            max_position_age=s.max_position_age,
            limits=limits,
            embed_router=s.embed_router,
            control_rate=s.control_rate,
            lockstep=s.lockstep,
            config_file=s.zenoh_config,
            thrust_hint=s.thrust_hint,
        )
    from tiltlink.link.mavlink.vehicle import MavlinkLink

    link = MavlinkLink(
        s.output,
        geometry,
        s.connect,
        target_system=s.target_system,
        target_component=s.target_component,
        max_rate=s.max_rate,
        lockstep=s.lockstep,
        max_age=s.max_age,
        max_position_age=s.max_position_age,
        limits=limits,
        signing_key=s.signing_key,
    )
    ep = link.transport.endpoint
    if not isinstance(ep, SerialEndpoint):
        return link
    tel = s.telemetry_rate or s.control_rate
    budget = mavlink_budget(ep.baud, s.output, s.control_rate, tel, s.signing_key is not None)
    return _budgeted(link, budget, "PX4's own onboard streams")


def xrce_serial_budget(s: LinkSettings, setpoint_topics: tuple[str, ...], ocm_every: int) -> Budget | None:
    """The budget of an ``xrce:serial:`` link (None over UDP): PX4's fixed publications in, the set points out."""
    from tiltlink.link.xrce.endpoint import parse_url

    ep = parse_url(s.connect or "")
    if not isinstance(ep, SerialEndpoint):
        return None
    return xrce_budget(ep.baud, setpoint_topics, s.control_rate, s.control_rate / ocm_every, s.px4_version or "main")


def _budgeted(link: VehicleLink, budget: Budget | None, own: str) -> VehicleLink:
    """``link`` with its serial budget's line to say at connect, with the share of what the autopilot sends
    unasked (``own`` names it); BadAddress (one line, the rate that would fit) when the budget does not fit."""
    if budget is None:
        return link
    if not budget.fits:
        raise BadAddress(budget.refusal())
    note = f"; {budget.line()}"
    if budget.own_bytes:
        note += f", of which {own} {100 * budget.own_bytes / budget.capacity:.0f} %"
    link.connect_note = note  # type: ignore[attr-defined]
    return link


__all__ = ["LinkSettings", "make_link", "xrce_serial_budget"]
