"""Constants of PX4's uORB messages that tiltlink and the SITL use (the .msg constants; they are not serialized).

Identical in every PX4 version from v1.14 on (VehicleStatus.msg). The command and result numbers the handshake
sends and reads (MAVLink's numbering, which VehicleCommand.msg and VehicleCommandAck.msg share) are in
``tiltlink.px4.handshake``.
"""

from __future__ import annotations

__all__ = [
    "ARMING_STATE_ARMED",
    "ARMING_STATE_DISARMED",
    "NAV_STATE",
    "NAV_STATE_AUTO_LAND",
    "NAV_STATE_AUTO_LOITER",
    "NAV_STATE_AUTO_RTL",
    "NAV_STATE_NAMES",
    "NAV_STATE_OFFBOARD",
    "NAV_STATE_POSCTL",
]

# VehicleStatus.arming_state (ARMING_STATE_*)
ARMING_STATE_DISARMED = 1
ARMING_STATE_ARMED = 2

NAV_STATE: dict[str, int] = {
    "MANUAL": 0,
    "ALTCTL": 1,
    "POSCTL": 2,
    "AUTO.MISSION": 3,
    "AUTO.LOITER": 4,
    "AUTO.RTL": 5,
    "ACRO": 10,
    "DESCEND": 12,
    "TERMINATION": 13,
    "OFFBOARD": 14,
    "STAB": 15,
    "AUTO.TAKEOFF": 17,
    "AUTO.LAND": 18,
    "AUTO.FOLLOW_TARGET": 19,
    "AUTO.PRECLAND": 20,
    "ORBIT": 21,
}
"""VehicleStatus.nav_state (NAVIGATION_STATE_*) by the name QGroundControl shows."""
NAV_STATE_NAMES: dict[int, str] = {v: k for k, v in NAV_STATE.items()}
"""nav_state -> name."""
NAV_STATE_POSCTL = NAV_STATE["POSCTL"]
NAV_STATE_AUTO_LOITER = NAV_STATE["AUTO.LOITER"]
NAV_STATE_AUTO_RTL = NAV_STATE["AUTO.RTL"]
NAV_STATE_OFFBOARD = NAV_STATE["OFFBOARD"]
NAV_STATE_AUTO_LAND = NAV_STATE["AUTO.LAND"]
