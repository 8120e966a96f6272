"""What the autopilot's modules share: its MAVLink identity, the message and command ids it handles, the
checks a number from a message must pass before it is used, and the frame change (via tiltlink.wire.frames)."""

from __future__ import annotations

import math

import numpy as np

from tiltlink.wire.frames import quat_nwu_flu_to_ned_frd, vec_nwu_to_ned

SYSID, COMPID = 1, 1
"""The autopilot's MAVLink system and component id (PX4: 1, 1)."""

# message ids
HEARTBEAT, SYS_STATUS, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED = 0, 1, 30, 31, 32
HIGHRES_IMU, EXTENDED_SYS_STATE, ODOMETRY, MESSAGE_INTERVAL, AUTOPILOT_VERSION = 105, 245, 331, 244, 148
GPS_RAW_INT, GLOBAL_POSITION_INT, VFR_HUD, BATTERY_STATUS, HOME_POSITION = 24, 33, 74, 147, 242

# MAV_CMD
CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_LAND, CMD_NAV_TAKEOFF, CMD_DO_SET_MODE, CMD_ARM_DISARM = 20, 21, 22, 176, 400
CMD_GET_MESSAGE_INTERVAL, CMD_SET_MESSAGE_INTERVAL, CMD_REQUEST_MESSAGE = 510, 511, 512
CMD_REQUEST_AUTOPILOT_CAPABILITIES, CMD_GET_HOME_POSITION = 520, 410


def for_us(target_system: int, target_component: int) -> bool:
    """Whether a message addressed to (system, component) is for this autopilot (0 = broadcast)."""
    return target_system in (0, SYSID) and target_component in (0, COMPID)


def finite(*xs: float) -> bool:
    """True when every number is finite (no NaN, no infinity)."""
    return all(math.isfinite(float(x)) for x in xs)


def msg_id(x: float) -> int | None:
    """A MAVLink message id (uint16 on the wire in MESSAGE_INTERVAL) from a command parameter, or None."""
    return int(x) if math.isfinite(x) and 0 <= x <= 0xFFFF else None


# -- frames (paper/internal: world NWU, body FLU  <->  wire: NED, FRD), via tiltlink.wire.frames--------------
def vec_ned(v: np.ndarray) -> np.ndarray:
    """A vector of the paper's frames (NWU/FLU) in PX4's (NED/FRD)."""
    return np.array(vec_nwu_to_ned((float(v[0]), float(v[1]), float(v[2]))))


def quat_ned(q: np.ndarray) -> np.ndarray:
    """A body FLU -> NWU quaternion as body FRD -> NED."""
    return np.array(quat_nwu_flu_to_ned_frd((float(q[0]), float(q[1]), float(q[2]), float(q[3]))))
