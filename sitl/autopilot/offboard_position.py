"""SET_POSITION_TARGET_LOCAL_NED (84) as PX4's mavlink_receiver reads it: a trajectory set point, or a refusal.

type_mask bits (POSITION_TARGET_TYPEMASK): 1/2/4 ignore x/y/z, 8/16/32 ignore vx/vy/vz, 64/128/256 ignore
afx/afy/afz, 512 the acceleration fields are a force, 1024 ignore yaw, 2048 ignore yaw rate. A field that is
not ignored but not finite counts as unset (PX4 passes the NaN on). Frames:

- MAV_FRAME_LOCAL_NED (1): position [m], velocity [m/s], acceleration [m/s^2] in the local NED frame whose
  origin is the start point.
- MAV_FRAME_BODY_NED (8): velocity and acceleration in the body frame (FRD), rotated to NED by the current
  attitude; any velocity (acceleration) ignore bit drops all three velocity (acceleration) fields; position is
  never used.
- any other frame (LOCAL_OFFSET_NED 7, BODY_OFFSET_NED 9, ...): refused, "coordinate frame N unsupported".

Refused as well, as PX4 does: acceleration given as a force ("force not supported"), and a message with no
usable position, velocity or acceleration ("invalid"). An accepted message is offboard proof of life whatever
the mode; its set point is flown only in OFFBOARD. Yaw [rad] and yaw rate [rad/s] are NED (about down).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.px4.control import quat_rotate
from sitl.px4.position import TrajectorySetpoint
from tiltlink.wire.mavlink import mavlink

__all__ = ["FRAME_BODY_NED", "FRAME_LOCAL_NED", "decode_local_ned"]

FRAME_LOCAL_NED, FRAME_BODY_NED = 1, 8
_IGN_X, _IGN_Y, _IGN_Z, _IGN_VX, _IGN_VY, _IGN_VZ = 1, 2, 4, 8, 16, 32
_IGN_AX, _IGN_AY, _IGN_AZ, _FORCE, _IGN_YAW, _IGN_YAW_RATE = 64, 128, 256, 512, 1024, 2048


def _pick(values: tuple[float, float, float], mask: int, bits: tuple[int, int, int]) -> np.ndarray:
    return np.array([math.nan if mask & b else float(x) for x, b in zip(values, bits, strict=True)])


def _finite_or_nan(v: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(v), v, math.nan)


def decode_local_ned(
    msg: mavlink.MAVLink_set_position_target_local_ned_message, q_ned: np.ndarray
) -> TrajectorySetpoint | str:
    """The set point of one message, or the reason PX4 gives for refusing it (its STATUSTEXT).

    ``q_ned``: the current attitude (body FRD -> NED), for MAV_FRAME_BODY_NED.
    """
    mask = int(msg.type_mask)
    frame = int(msg.coordinate_frame)
    vel_in = (msg.vx, msg.vy, msg.vz)
    acc_in = (msg.afx, msg.afy, msg.afz)
    if frame == FRAME_LOCAL_NED:
        pos = _pick((msg.x, msg.y, msg.z), mask, (_IGN_X, _IGN_Y, _IGN_Z))
        vel = _pick(vel_in, mask, (_IGN_VX, _IGN_VY, _IGN_VZ))
        acc = _pick(acc_in, mask, (_IGN_AX, _IGN_AY, _IGN_AZ))
    elif frame == FRAME_BODY_NED:
        pos = np.full(3, math.nan)
        if mask & (_IGN_VX | _IGN_VY | _IGN_VZ):
            vel = np.full(3, math.nan)
        else:
            vel = quat_rotate(q_ned, np.array(vel_in, float))
        if mask & (_IGN_AX | _IGN_AY | _IGN_AZ):
            acc = np.full(3, math.nan)
        else:
            acc = quat_rotate(q_ned, np.array(acc_in, float))
    else:
        return f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {frame} unsupported"
    pos, vel, acc = _finite_or_nan(pos), _finite_or_nan(vel), _finite_or_nan(acc)
    has_acc = bool(np.isfinite(acc).any())
    if has_acc and mask & _FORCE:
        return "SET_POSITION_TARGET_LOCAL_NED force not supported"
    if not (np.isfinite(pos).any() or np.isfinite(vel).any() or has_acc):
        return "SET_POSITION_TARGET_LOCAL_NED invalid"
    yaw = math.nan if mask & _IGN_YAW else float(msg.yaw)
    yawspeed = math.nan if mask & _IGN_YAW_RATE else float(msg.yaw_rate)
    return TrajectorySetpoint(
        pos, vel, acc, yaw if math.isfinite(yaw) else math.nan, yawspeed if math.isfinite(yawspeed) else math.nan
    )
