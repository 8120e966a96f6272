"""Constants of PX4's uORB messages that tiltlink and the SITL use (the .msg constants; they are not serialized).

Identical in every PX4 version from v1.14 on (VehicleStatus.msg, VehicleCommand.msg, VehicleCommandAck.msg).
"""

from __future__ import annotations

__all__ = [
    "ARMING_STATE_ARMED",
    "ARMING_STATE_DISARMED",
    "CMD_COMPONENT_ARM_DISARM",
    "CMD_DO_SET_MODE",
    "CMD_NAV_LAND",
    "NAV_STATE",
    "NAV_STATE_AUTO_LAND",
    "NAV_STATE_AUTO_LOITER",
    "NAV_STATE_AUTO_RTL",
    "NAV_STATE_NAMES",
    "NAV_STATE_OFFBOARD",
    "NAV_STATE_POSCTL",
    "RESULT_NAMES",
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

# VehicleCommand.command (VEHICLE_CMD_*, MAVLink's MAV_CMD numbering)
CMD_NAV_LAND = 21
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400

RESULT_NAMES: dict[int, str] = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}
"""VehicleCommandAck.result (VEHICLE_CMD_RESULT_*, MAVLink's MAV_RESULT numbering) -> name."""
