"""The rest of PX4's onboard-link stream set: what PX4 also sends on UDP 14540 by default that no client of this
SITL reads, so a client pays for it as it does against PX4 (a datagram and a frame check per message).

PX4's mavlink module starts the onboard mode with these streams among others (rates [Hz] as PX4 sends them,
observed on PX4 SITL with SIH): ALTITUDE, ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED, SERVO_OUTPUT_RAW and
TIMESYNC at 10, SYSTEM_TIME and ESTIMATOR_STATUS at 1, VIBRATION at 0.5 (its ESC, camera, distance-sensor and
ADS-B streams need hardware SIH does not simulate). The values are plausible, from the autopilot's state, not
PX4's exact estimator outputs: ALTITUDE from the position, ATTITUDE_TARGET from the offboard set point (the
vehicle's attitude when it streams rates), POSITION_TARGET_LOCAL_NED the current position, SERVO_OUTPUT_RAW the
rotor commands as PWM (1000-2000 us armed, 900 disarmed), TIMESYNC PX4's own request (tc1 = 0).
"""

from __future__ import annotations

import math
import time
from typing import Protocol

import numpy as np

from sitl.autopilot.common import quat_ned, vec_ned
from sitl.config import VehicleParams
from sitl.dynamics import Vehicle
from sitl.px4 import modes as pm
from tiltlink.wire.mavlink import mavlink

SERVO_OUTPUT_RAW, ALTITUDE, ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED = 36, 141, 83, 85
TIMESYNC, SYSTEM_TIME, ESTIMATOR_STATUS, VIBRATION = 111, 2, 230, 241

ONBOARD_RATES_HZ: dict[int, float] = {
    ALTITUDE: 10.0,
    ATTITUDE_TARGET: 10.0,
    POSITION_TARGET_LOCAL_NED: 10.0,
    SERVO_OUTPUT_RAW: 10.0,
    TIMESYNC: 10.0,
    SYSTEM_TIME: 1.0,
    ESTIMATOR_STATUS: 1.0,
    VIBRATION: 0.5,
}
"""PX4's onboard-link defaults [Hz] of the streams here."""
ONBOARD_STREAM_NAMES = {
    "altitude": ALTITUDE,
    "attitude_target": ATTITUDE_TARGET,
    "position_target_local_ned": POSITION_TARGET_LOCAL_NED,
    "servo_output_raw": SERVO_OUTPUT_RAW,
    "timesync": TIMESYNC,
    "system_time": SYSTEM_TIME,
    "estimator_status": ESTIMATOR_STATUS,
    "vibration": VIBRATION,
}
"""Their names in ``[sim.autopilot.rates]``."""
#: ESTIMATOR_STATUS flags: attitude, velocity (horizontal, vertical), position (relative, absolute, vertical),
#: predicted horizontal position (relative, absolute): what a healthy EKF with GPS reports
ESTIMATOR_FLAGS = 0x3F | 0x100 | 0x200
PWM_DISARMED, PWM_MIN, PWM_MAX = 900, 1000, 2000


class OnboardSource(Protocol):
    """What these streams read of the autopilot (``AutopilotCore``)."""

    t: float
    """Simulated time [s]."""
    params: VehicleParams
    vehicle: Vehicle
    commander: pm.Commander
    u_rel: np.ndarray
    """Relative rotor thrusts [0..1] of the last step."""

    sp_kind: str | None
    """The offboard set point's kind ("attitude", "rates", ...), None before one."""
    sp_q: np.ndarray
    """Attitude set point (w, x, y, z; body FRD -> NED), as received."""
    sp_rates: np.ndarray
    """Body-rate set point FRD [rad/s], as received."""
    sp_thrust: float
    """Normalized thrust set point [0..1]."""


def emit_onboard(mav: mavlink.MAVLink, src: OnboardSource, mid: int, t_ms: int, t_us: int) -> None:
    """Send one message of the streams here (``ONBOARD_RATES_HZ``) now."""
    st = src.vehicle.state
    if mid == SERVO_OUTPUT_RAW:
        armed = src.commander.armed
        pwm = [round(PWM_MIN + (PWM_MAX - PWM_MIN) * float(u)) if armed else PWM_DISARMED for u in src.u_rel[:8]]
        pwm += [0] * (8 - len(pwm))
        mav.servo_output_raw_send(t_us & 0xFFFFFFFF, 0, *pwm)
        return
    if mid == TIMESYNC:
        mav.timesync_send(0, int(src.t * 1e9))
        return
    if mid == SYSTEM_TIME:
        mav.system_time_send(int(time.time() * 1e6), t_ms)
        return
    if mid == ESTIMATOR_STATUS:
        mav.estimator_status_send(t_us, ESTIMATOR_FLAGS, 0.1, 0.1, 0.1, 0.1, 0.0, 0.0, 0.5, 0.8)
        return
    if mid == VIBRATION:
        mav.vibration_send(t_us, 0.01, 0.01, 0.01, 0, 0, 0)
        return
    p = vec_ned(st.p)
    if mid == ALTITUDE:
        up = -float(p[2])
        amsl = src.params.sim.home_alt_m + up
        mav.altitude_send(t_us, amsl, amsl, up, up, math.nan, math.nan)
    elif mid == ATTITUDE_TARGET:
        q = src.sp_q if src.sp_kind == "attitude" else quat_ned(st.q)
        w = src.sp_rates if src.sp_kind == "rates" else np.zeros(3)
        mav.attitude_target_send(t_ms, 0, [float(x) for x in q], float(w[0]), float(w[1]), float(w[2]),
                                 float(src.sp_thrust))  # fmt: skip
    elif mid == POSITION_TARGET_LOCAL_NED:
        nan = math.nan
        mav.position_target_local_ned_send(t_ms, mavlink.MAV_FRAME_LOCAL_NED, 0, float(p[0]), float(p[1]),
                                           float(p[2]), 0.0, 0.0, 0.0, nan, nan, nan, nan, nan)  # fmt: skip


__all__ = ["ONBOARD_RATES_HZ", "ONBOARD_STREAM_NAMES", "OnboardSource", "emit_onboard"]
