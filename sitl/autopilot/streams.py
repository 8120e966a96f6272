"""The autopilot's telemetry streams: PX4's default rates, scheduling on simulated time, MAV_CMD_SET_MESSAGE_INTERVAL,
and the messages themselves in PX4's frames (earth NED with the origin at the start point, body FRD)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

from sitl.autopilot.common import (
    ATTITUDE,
    ATTITUDE_QUATERNION,
    EXTENDED_SYS_STATE,
    HEARTBEAT,
    HIGHRES_IMU,
    LOCAL_POSITION_NED,
    ODOMETRY,
    SYS_STATUS,
    finite,
    quat_ned,
    vec_ned,
)
from sitl.config import VehicleParams
from sitl.dynamics import Vehicle
from sitl.frames import MAG_FIELD_NED_GAUSS, baro_from_altitude, rotate_to_body
from sitl.mav import mavlink
from sitl.px4 import modes as pm
from sitl.px4.control import euler_of

__all__ = ["DEFAULT_RATES_HZ", "STREAM_NAMES", "Stream", "Telemetry", "TelemetrySource"]

DEFAULT_RATES_HZ: dict[int, float] = {
    HEARTBEAT: 1.0,
    SYS_STATUS: 1.0,
    ATTITUDE: 100.0,
    ATTITUDE_QUATERNION: 50.0,
    HIGHRES_IMU: 50.0,
    LOCAL_POSITION_NED: 30.0,
    ODOMETRY: 30.0,
    EXTENDED_SYS_STATE: 5.0,
}
"""PX4's onboard-link defaults [Hz] for the streams this SITL emits."""
STREAM_NAMES = {
    "heartbeat": HEARTBEAT,
    "sys_status": SYS_STATUS,
    "attitude": ATTITUDE,
    "attitude_quaternion": ATTITUDE_QUATERNION,
    "highres_imu": HIGHRES_IMU,
    "local_position_ned": LOCAL_POSITION_NED,
    "odometry": ODOMETRY,
    "extended_sys_state": EXTENDED_SYS_STATE,
}
"""The stream names of ``[sim.autopilot.rates]``."""


class TelemetrySource(Protocol):
    """What the telemetry reads from the autopilot (``AutopilotCore``)."""

    t: float
    """Simulated time [s]."""
    params: VehicleParams
    vehicle: Vehicle
    commander: pm.Commander

    def landed_state(self) -> int:
        """MAV_LANDED_STATE."""
        ...


@dataclass
class Stream:
    """One telemetry stream's schedule."""

    interval: float  # [s]; <= 0: off
    default: float
    next_t: float = 0.0


class Telemetry:
    """The streams of one autopilot, sent through ``mav`` (a pymavlink encoder whose file sends to the peer)."""

    def __init__(self, mav: mavlink.MAVLink, source: TelemetrySource, rates_hz: dict[int, float], dt: float) -> None:
        """``rates_hz`` per message id [Hz] (<= 0: off); ``dt`` [s] the physics step, the shortest interval."""
        self.mav = mav
        self.source = source
        self.dt = dt
        self.streams = {mid: Stream(self._interval(hz), self._interval(hz)) for mid, hz in rates_hz.items()}
        self.last_heartbeat_wall = -math.inf
        """time.monotonic() of the last HEARTBEAT sent [s] (the server keeps one going every wall second)."""

    def _interval(self, hz: float) -> float:
        return 0.0 if hz <= 0.0 else max(1.0 / hz, self.dt)

    # -- schedule -------------------------------------------------------------------------------------------
    def start(self) -> None:
        """Send the first HEARTBEAT now; the stream's next one is one interval later."""
        self.send_heartbeat()
        self.streams[HEARTBEAT].next_t = self.streams[HEARTBEAT].interval

    def update(self) -> None:
        """Send every stream that is due at the source's simulated time."""
        t = self.source.t
        for mid, s in self.streams.items():
            if s.interval > 0.0 and t + 1e-9 >= s.next_t:
                s.next_t = s.next_t + s.interval if s.next_t + s.interval > t else t + s.interval
                self.emit(mid)

    def set_interval(self, mid_f: float, interval_us: float) -> int:
        """MAV_CMD_SET_MESSAGE_INTERVAL (param1 message id, param2 interval [us]: -1 off, 0 default): MAV_RESULT."""
        if not finite(mid_f, interval_us) or int(mid_f) not in self.streams:
            return pm.FAILED
        s = self.streams[int(mid_f)]
        if interval_us < 0:
            s.interval = 0.0
        elif interval_us == 0:
            s.interval = s.default
        else:
            s.interval = max(interval_us * 1e-6, self.dt)  # at most the physics rate
        s.next_t = self.source.t
        return pm.ACCEPTED

    def send_interval(self, mid: int) -> None:
        """MESSAGE_INTERVAL for one message id (-1: not sent)."""
        s = self.streams.get(mid)
        interval_us = -1 if s is None or s.interval <= 0.0 else min(round(s.interval * 1e6), 2**31 - 1)
        self.mav.message_interval_send(mid, interval_us)

    # -- the messages ---------------------------------------------------------------------------------------
    def send_heartbeat(self) -> None:
        src = self.source
        base, custom, status = src.commander.heartbeat(src.t)
        self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, custom, status, 3)
        self.last_heartbeat_wall = time.monotonic()

    def emit(self, mid: int) -> None:
        """Send one message of a stream now."""
        mav = self.mav
        if mid == HEARTBEAT:
            self.send_heartbeat()
            return
        src = self.source
        t_ms = int(src.t * 1000.0) & 0xFFFFFFFF
        t_us = int(src.t * 1e6)
        st = src.vehicle.state
        q = quat_ned(st.q)
        w = vec_ned(st.w)
        if mid == ATTITUDE:
            roll, pitch, yaw = euler_of(q)
            mav.attitude_send(t_ms, roll, pitch, yaw, w[0], w[1], w[2])
        elif mid == ATTITUDE_QUATERNION:
            mav.attitude_quaternion_send(t_ms, q[0], q[1], q[2], q[3], w[0], w[1], w[2], [0.0] * 4)
        elif mid == LOCAL_POSITION_NED:
            p, v = vec_ned(st.p), vec_ned(st.v)
            mav.local_position_ned_send(t_ms, p[0], p[1], p[2], v[0], v[1], v[2])
        elif mid == ODOMETRY:
            p, v = vec_ned(st.p), vec_ned(st.v)
            nan21 = [math.nan] * 21
            mav.odometry_send(
                t_us, 1, 1, p[0], p[1], p[2], list(q), v[0], v[1], v[2], w[0], w[1], w[2], nan21, nan21, 0, 2, 100
            )
        elif mid == HIGHRES_IMU:
            sf, gyro = src.vehicle.imu()
            a, g = vec_ned(sf), vec_ned(gyro)
            mag = rotate_to_body(q, MAG_FIELD_NED_GAUSS)
            alt = src.params.sim.home_alt_m + float(st.p[2])
            pressure, temperature = baro_from_altitude(alt)
            mav.highres_imu_send(
                t_us, a[0], a[1], a[2], g[0], g[1], g[2], mag[0], mag[1], mag[2], pressure, 0.0, alt, temperature, 63, 0
            )
        elif mid == SYS_STATUS:
            sensors = 0x1 | 0x2 | 0x4 | 0x8 | 0x8000 | 0x200000  # gyro accel mag baro motors ahrs
            mav.sys_status_send(sensors, sensors, sensors, 250, 16200, -1, -1, 0, 0, 0, 0, 0, 0)
        elif mid == EXTENDED_SYS_STATE:
            mav.extended_sys_state_send(0, src.landed_state())
