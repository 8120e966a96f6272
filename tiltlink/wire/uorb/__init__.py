"""PX4's uORB message descriptions per PX4 version, as data, and the lookup of their CDR layouts.

Each message is one module here (``vehicle_status.py`` …) holding the field lists of its ``msg/<Message>.msg``
revisions; :func:`layout` compiles the one a PX4 version carries into a :class:`~tiltlink.wire.cdr.Layout`.
The field lists were generated from PX4's message package mirror ``PX4/px4_msgs`` (PX4's CI copies
PX4-Autopilot's ``msg/`` there for every release branch and main) and are checked in the tests against the body
sizes those texts give, and against bodies PX4 main sent and accepted. The PX4 versions and the snapshot each
came from (:data:`SOURCES`):

- ``v1.14``: px4_msgs tag v1.14.0 (= release/1.14, commit ffb6e80)
- ``v1.15``: px4_msgs tag v1.15.4 (= release/1.15, commit a1045ec)
- ``v1.16``: px4_msgs tag v1.16.2 (= release/1.16, commit 392e831)
- ``v1.17``: px4_msgs tag v1.17.0 (= release/1.17, commit 86d8239, PX4 a6453680)
- ``main``: px4_msgs 81c519a = PX4 main f00e46f6 of 2026-03-18, the build observed on the wire (Zenoh and
  uXRCE-DDS; vehicle_status_v2). Later revisions of versioned messages on main (vehicle_status v3 and v4, up to
  px4_msgs a4a9864 = PX4 03bf4a5e of 2026-07-23) are carried without a PX4 version and found by their
  MESSAGE_VERSION (:func:`layout_for_version`), which uXRCE-DDS announces in the ``_vN`` topic name.

Between v1.14 and main, of the messages here, OffboardControlMode (``actuator`` split into ``thrust_and_torque``
and ``direct_actuator``), VehicleCommand (``source_component`` u8 -> u16), VehicleCommandAck
(``target_component`` u8 -> u16), VehicleLocalPosition, VehicleStatus and BatteryStatus changed; the others did
not.
"""

from __future__ import annotations

from types import MappingProxyType

from tiltlink.wire.cdr import Layout
from tiltlink.wire.uorb import (
    actuator_motors,
    battery_status,
    mode_completed,
    offboard_control_mode,
    sensor_combined,
    sensor_gps,
    vehicle_angular_velocity,
    vehicle_attitude,
    vehicle_command,
    vehicle_command_ack,
    vehicle_control_mode,
    vehicle_global_position,
    vehicle_land_detected,
    vehicle_local_position,
    vehicle_odometry,
    vehicle_rates_setpoint,
    vehicle_status,
    vehicle_thrust_setpoint,
    vehicle_torque_setpoint,
)
from tiltlink.wire.uorb.revision import Revision

__all__ = [
    "MESSAGES",
    "PX4_VERSIONS",
    "SOURCES",
    "Revision",
    "UnknownLayoutError",
    "layout",
    "layout_for_version",
    "message_version",
    "px4_versions_with",
    "revisions",
]

PX4_VERSIONS: tuple[str, ...] = ("v1.14", "v1.15", "v1.16", "v1.17", "main")
"""The PX4 versions whose layouts are carried, oldest first."""
SOURCES = MappingProxyType(
    {
        "v1.14": "PX4/px4_msgs v1.14.0 (release/1.14, ffb6e80)",
        "v1.15": "PX4/px4_msgs v1.15.4 (release/1.15, a1045ec)",
        "v1.16": "PX4/px4_msgs v1.16.2 (release/1.16, 392e831)",
        "v1.17": "PX4/px4_msgs v1.17.0 (release/1.17, 86d8239; PX4 a64536802b5a)",
        "main": "PX4/px4_msgs 81c519a (PX4 main f00e46f61856, 2026-03-18)",
    }
)
"""PX4 version -> the message snapshot its field lists came from."""

_REVISIONS: MappingProxyType[str, tuple[Revision, ...]] = MappingProxyType(
    {
        "ActuatorMotors": actuator_motors.REVISIONS,
        "BatteryStatus": battery_status.REVISIONS,
        "ModeCompleted": mode_completed.REVISIONS,
        "OffboardControlMode": offboard_control_mode.REVISIONS,
        "SensorCombined": sensor_combined.REVISIONS,
        "SensorGps": sensor_gps.REVISIONS,
        "VehicleAngularVelocity": vehicle_angular_velocity.REVISIONS,
        "VehicleAttitude": vehicle_attitude.REVISIONS,
        "VehicleCommand": vehicle_command.REVISIONS,
        "VehicleCommandAck": vehicle_command_ack.REVISIONS,
        "VehicleControlMode": vehicle_control_mode.REVISIONS,
        "VehicleGlobalPosition": vehicle_global_position.REVISIONS,
        "VehicleLandDetected": vehicle_land_detected.REVISIONS,
        "VehicleLocalPosition": vehicle_local_position.REVISIONS,
        "VehicleOdometry": vehicle_odometry.REVISIONS,
        "VehicleRatesSetpoint": vehicle_rates_setpoint.REVISIONS,
        "VehicleStatus": vehicle_status.REVISIONS,
        "VehicleThrustSetpoint": vehicle_thrust_setpoint.REVISIONS,
        "VehicleTorqueSetpoint": vehicle_torque_setpoint.REVISIONS,
    }
)
MESSAGES: tuple[str, ...] = tuple(_REVISIONS)
"""The message types carried (``px4_msgs::msg::dds_::<Message>_`` on the wire)."""
_LAYOUTS: MappingProxyType[tuple[str, Revision], Layout] = MappingProxyType(
    {(name, rev): Layout(name, rev.fields) for name, revs in _REVISIONS.items() for rev in revs}
)


class UnknownLayoutError(LookupError):
    """No carried layout fits the message / PX4 version / message version asked for."""


def revisions(message: str) -> tuple[Revision, ...]:
    """Every carried revision of ``message`` (e.g. ``VehicleStatus``), oldest PX4 version first."""
    try:
        return _REVISIONS[message]
    except KeyError:
        raise UnknownLayoutError(f"no layouts of message {message!r} (known: {', '.join(MESSAGES)})") from None


def _revision(message: str, px4_version: str) -> Revision:
    if px4_version not in PX4_VERSIONS:
        raise UnknownLayoutError(f"unknown PX4 version {px4_version!r} (known: {', '.join(PX4_VERSIONS)})")
    return next(rev for rev in revisions(message) if px4_version in rev.px4)


def layout(message: str, px4_version: str) -> Layout:
    """The layout of ``message`` as PX4 ``px4_version`` (one of :data:`PX4_VERSIONS`) serializes it."""
    return _LAYOUTS[(message, _revision(message, px4_version))]


def message_version(message: str, px4_version: str) -> int:
    """``message``'s MESSAGE_VERSION in ``px4_version`` (0 before v1.16): the ``_vN`` of its uXRCE-DDS name."""
    return _revision(message, px4_version).version


def px4_versions_with(message: str, version: int) -> tuple[str, ...]:
    """The PX4 versions whose ``message`` has MESSAGE_VERSION ``version``."""
    return tuple(p for rev in revisions(message) if rev.version == version for p in rev.px4)


def layout_for_version(message: str, version: int, px4_version: str | None = None) -> Layout:
    """The layout of ``message`` with MESSAGE_VERSION ``version`` (as a ``_vN`` topic name announces it).

    Version 0 spans several layouts before v1.16 (the .msg had no version then): ``px4_version`` picks among
    them, and among any other revisions sharing a version. Raises :class:`UnknownLayoutError` when no carried
    revision has that version, or several do and ``px4_version`` does not decide.
    """
    found = [rev for rev in revisions(message) if rev.version == version]
    if px4_version is not None and len(found) > 1:
        found = [rev for rev in found if px4_version in rev.px4] or found
    if not found:
        known = sorted({rev.version for rev in revisions(message)})
        raise UnknownLayoutError(f"{message} version {version} is not carried (known versions: {known})")
    if len(found) > 1:
        raise UnknownLayoutError(
            f"{message} version {version} has {len(found)} layouts ({', '.join('/'.join(r.px4) for r in found)}): "
            "name the PX4 version"
        )
    return _LAYOUTS[(message, found[0])]
