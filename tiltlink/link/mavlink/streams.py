"""Which of PX4's onboard-link streams the bridge asks for, at which rate, and which it turns off.

PX4's onboard mode (the link on UDP 14540) starts with about 400 messages/s of its own choosing (mavlink_main's
onboard stream list; ``docs/px4.md`` has the table): ATTITUDE 100 Hz, HIGHRES_IMU, GLOBAL_POSITION_INT and
ATTITUDE_QUATERNION 50 Hz, LOCAL_POSITION_NED and ODOMETRY 30 Hz, a dozen more at 10 Hz and below. Every
message costs the bridge a datagram read and a frame check (about 12 us here, two system calls) whether it is
used or not, so the plan asks for exactly what the loop reads:

- ATTITUDE_QUATERNION at the control rate: each sample is a control cycle;
- LOCAL_POSITION_NED at the control rate up to ``POSITION_MAX_HZ``: the position loop (48)-(52) works on a
  time scale of seconds, and PX4's estimator gave at most about 120 Hz of it when 250 Hz was asked;
- ATTITUDE, HIGHRES_IMU, GLOBAL_POSITION_INT and ODOMETRY off (interval -1, which PX4 honours: its
  ``set_message_interval`` stops the stream): 230 messages/s the bridge never reads. ODOMETRY is turned off only
  once LOCAL_POSITION_NED was accepted, since it is the position source's fallback.

HEARTBEAT, EXTENDED_SYS_STATE (landed state), SYS_STATUS, COMMAND_ACK and the 10 Hz streams keep PX4's rates:
the bridge reads the first ones, and the rest are a few tens of messages a second (asking costs a round trip
per stream at connect). ``RESTORE_INTERVAL_US`` (0: PX4's default rate) is what ``close`` asks for every
stream the plan changed, so the next client of the link gets PX4's defaults back.
"""

from __future__ import annotations

from tiltlink.wire.mavlink import mavlink

ATTITUDE_QUATERNION = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY
#: [Hz] the most LOCAL_POSITION_NED asked for
POSITION_MAX_HZ = 100.0
#: streams of PX4's onboard set the bridge does not read, turned off (ODOMETRY: after LOCAL_POSITION_NED)
UNUSED = (
    mavlink.MAVLINK_MSG_ID_ATTITUDE,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    ODOMETRY,
)
#: SET_MESSAGE_INTERVAL param2 for "PX4's default rate" (v1.13 and later; -1 is off)
RESTORE_INTERVAL_US = 0.0


def telemetry_plan(rate_hz: float) -> dict[int, float]:
    """Message id -> rate [Hz] to ask PX4 for at control rate ``rate_hz`` (0: off), in the order to ask."""
    plan = {ATTITUDE_QUATERNION: rate_hz, LOCAL_POSITION_NED: min(rate_hz, POSITION_MAX_HZ)}
    plan.update(dict.fromkeys(UNUSED, 0.0))
    return plan


def interval_us(rate_hz: float) -> float:
    """SET_MESSAGE_INTERVAL param2 [us] for ``rate_hz`` [Hz]: -1 (off) for 0 or less."""
    return 1e6 / rate_hz if rate_hz > 0 else -1.0


__all__ = [
    "ATTITUDE_QUATERNION",
    "LOCAL_POSITION_NED",
    "ODOMETRY",
    "POSITION_MAX_HZ",
    "RESTORE_INTERVAL_US",
    "UNUSED",
    "interval_us",
    "telemetry_plan",
]
