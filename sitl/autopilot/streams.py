"""The autopilot's telemetry streams: PX4's default rates, scheduling on simulated time, MAV_CMD_SET_MESSAGE_INTERVAL,
and the messages themselves in PX4's frames (earth NED with the origin at the start point, body FRD)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sitl.autopilot.battery import Battery
from sitl.autopilot.common import (
    ATTITUDE,
    ATTITUDE_QUATERNION,
    BATTERY_STATUS,
    EXTENDED_SYS_STATE,
    GLOBAL_POSITION_INT,
    GPS_RAW_INT,
    HEARTBEAT,
    HIGHRES_IMU,
    HOME_POSITION,
    LOCAL_POSITION_NED,
    ODOMETRY,
    SYS_STATUS,
    VFR_HUD,
    finite,
    quat_ned,
    vec_ned,
)
from sitl.autopilot.onboard_streams import ONBOARD_RATES_HZ, ONBOARD_STREAM_NAMES, emit_onboard
from sitl.config import VehicleParams
from sitl.dynamics import State, Vehicle
from sitl.px4 import modes as pm
from sitl.px4.control import euler_of, yaw_of
from sitl.sensors import MAG_FIELD_NED_GAUSS, baro_from_altitude, rotate_to_body
from tiltlink.wire.frames import geodetic_from_local_ned
from tiltlink.wire.mavlink import mavlink

__all__ = [
    "DEFAULT_RATES_HZ",
    "ESTIMATOR_MAX_HZ",
    "MAX_RATES_HZ",
    "STREAM_NAMES",
    "Stream",
    "Telemetry",
    "TelemetrySource",
]

DEFAULT_RATES_HZ: dict[int, float] = {
    HEARTBEAT: 1.0,
    SYS_STATUS: 5.0,
    ATTITUDE: 100.0,
    ATTITUDE_QUATERNION: 50.0,
    HIGHRES_IMU: 50.0,
    LOCAL_POSITION_NED: 30.0,
    ODOMETRY: 30.0,
    EXTENDED_SYS_STATE: 5.0,
    GLOBAL_POSITION_INT: 50.0,
    GPS_RAW_INT: 8.0,
    VFR_HUD: 10.0,
    HOME_POSITION: 0.5,
    BATTERY_STATUS: 0.5,
    **ONBOARD_RATES_HZ,
}
"""PX4's onboard-link defaults [Hz] for the streams this SITL emits (observed on PX4 main: ATTITUDE 98,
GLOBAL_POSITION_INT 49, GPS_RAW_INT 7.8, VFR_HUD 10, SYS_STATUS 5, HOME_POSITION and BATTERY_STATUS 0.4), with
the rest of PX4's onboard set (``sitl.autopilot.onboard_streams``): about 400 messages/s before a client asks."""
ESTIMATOR_MAX_HZ = 120.0
"""[Hz] the most of the estimator's position PX4 sends: EKF2 publishes vehicle_local_position and vehicle_odometry at
about 120 Hz (122 Hz observed on PX4 main), so LOCAL_POSITION_NED or ODOMETRY asked faster (250 Hz) comes no
faster, and a client flying on it must cope with a position older than the attitude (up to one 8 ms interval)."""
MAX_RATES_HZ: dict[int, float] = {LOCAL_POSITION_NED: ESTIMATOR_MAX_HZ, ODOMETRY: ESTIMATOR_MAX_HZ}
"""The streams PX4 cannot send at any asked rate [Hz]: a SET_MESSAGE_INTERVAL or configured rate above is capped."""
STREAM_NAMES = {
    "heartbeat": HEARTBEAT,
    "sys_status": SYS_STATUS,
    "attitude": ATTITUDE,
    "attitude_quaternion": ATTITUDE_QUATERNION,
    "highres_imu": HIGHRES_IMU,
    "local_position_ned": LOCAL_POSITION_NED,
    "odometry": ODOMETRY,
    "extended_sys_state": EXTENDED_SYS_STATE,
    "global_position_int": GLOBAL_POSITION_INT,
    "gps_raw_int": GPS_RAW_INT,
    "vfr_hud": VFR_HUD,
    "home_position": HOME_POSITION,
    "battery_status": BATTERY_STATUS,
    **ONBOARD_STREAM_NAMES,
}
"""The stream names of ``[sim.autopilot.rates]``."""

SENSORS_PRESENT = 50348079
"""SYS_STATUS onboard_control_sensors_present as PX4's SIH reported it (gyro, accel, mag, baro, GPS, motors,
AHRS, ...); enabled 50413615; health 320915519 with bit 28 (PREARM_CHECK) set when arming would be accepted."""
SENSORS_ENABLED = 50413615
SENSORS_HEALTH = 320915519
PREARM_CHECK = 1 << 28


class TelemetrySource(Protocol):
    """What the telemetry reads from the autopilot (``AutopilotCore``)."""

    t: float
    """Simulated time [s]."""
    params: VehicleParams
    vehicle: Vehicle
    commander: pm.Commander
    u_rel: np.ndarray
    """Relative rotor thrusts [0..1] of the last step (the throttle, the battery load)."""

    @property
    def estimate(self) -> State:
        """The state PX4's estimator reports (every stream but the sensors' HIGHRES_IMU reads it)."""
        ...

    def landed_state(self) -> int:
        """MAV_LANDED_STATE."""
        ...


#: the order of streams due at the same instant: the estimator's position first, the attitude (what a client's
#: control cycle runs on) last, so a client reading the datagrams in order has that instant's position when its
#: cycle starts (in lockstep, streams no faster than the control rate go out at each period's end: `step_period`)
EMIT_ORDER = {LOCAL_POSITION_NED: 0, ODOMETRY: 0, ATTITUDE: 2, ATTITUDE_QUATERNION: 2}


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
        self.step_period = 0.0
        """Lockstep: the control period [s] (0: real time). A stream no faster than it goes out once at the end of
        each period (``update(step_end=True)``, in `EMIT_ORDER`) with the state after the step, instead of at the
        physics sub-step it fell due in; faster streams keep their sub-step times."""
        order = sorted(rates_hz, key=lambda mid: EMIT_ORDER.get(mid, 1))  # due together: position first
        self.streams = {
            mid: Stream(self._interval(mid, rates_hz[mid]), self._interval(mid, rates_hz[mid])) for mid in order
        }
        self._next_due = 0.0
        """The earliest next_t over the streams [s]: ``update`` does nothing before it (the per-step cost)."""
        self.battery = Battery()
        sp = source.params.sim
        self.home = (sp.home_lat_deg, sp.home_lon_deg, sp.home_alt_m)
        """HOME_POSITION (lat [deg], lon [deg], alt [m] AMSL): the start point, the local origin (RTL's target)."""
        self.last_heartbeat_wall = -math.inf
        """time.monotonic() of the last HEARTBEAT sent [s] (the server keeps one going every wall second)."""

    def _interval(self, mid: int, hz: float) -> float:
        """The stream's interval [s] at ``hz`` (<= 0: off, 0.0), no shorter than the physics step or PX4's cap."""
        return 0.0 if hz <= 0.0 else max(1.0 / min(hz, MAX_RATES_HZ.get(mid, hz)), self.dt)

    # -- schedule -------------------------------------------------------------------------------------------
    def start(self) -> None:
        """Send the first HEARTBEAT now; the stream's next one is one interval later."""
        self.send_heartbeat()
        self.streams[HEARTBEAT].next_t = self.streams[HEARTBEAT].interval

    def update(self, step_end: bool = False) -> None:
        """Send every stream that is due at the source's simulated time: after a physics sub-step the fast
        streams, at the end of a lockstep period (``step_end``) the per-step ones (``step_period``)."""
        t = self.source.t
        if not step_end and t + 1e-9 < self._next_due:
            return
        period = self.step_period
        due = math.inf
        for mid, s in self.streams.items():
            if s.interval <= 0.0:
                continue
            per_step = period > 0.0 and s.interval + 1e-9 >= period
            if per_step != step_end:
                if not per_step:
                    due = min(due, s.next_t)
                continue
            if t + 1e-9 >= s.next_t:
                s.next_t = s.next_t + s.interval if s.next_t + s.interval > t else t + s.interval
                self.emit(mid)
            if not per_step:
                due = min(due, s.next_t)
        self._next_due = due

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
            s.interval = self._interval(int(mid_f), 1e6 / interval_us)  # at most the physics rate and PX4's cap
        s.next_t = self.source.t
        self._next_due = min(self._next_due, s.next_t)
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
        st = src.estimate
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
            sf, gyro = src.vehicle.imu()  # the sensors: the true state, the IMU model's noise
            a, g = vec_ned(sf), vec_ned(gyro)
            truth = src.vehicle.values
            mag = rotate_to_body(quat_ned(np.array(truth[6:10])), MAG_FIELD_NED_GAUSS)
            alt = src.params.sim.home_alt_m + truth[2]
            pressure, temperature = baro_from_altitude(alt)
            mav.highres_imu_send(
                t_us, a[0], a[1], a[2], g[0], g[1], g[2], mag[0], mag[1], mag[2], pressure, 0.0, alt, temperature, 63, 0
            )
        elif mid == EXTENDED_SYS_STATE:
            mav.extended_sys_state_send(0, src.landed_state())
        elif mid in ONBOARD_RATES_HZ:
            emit_onboard(mav, src, mid, t_ms, t_us)  # type: ignore[arg-type]  # AutopilotCore: an OnboardSource
        else:
            self._emit_ground(mid, t_ms, t_us)

    def _battery_now(self) -> Battery:
        src = self.source
        load = float(np.mean(src.u_rel)) if src.commander.armed and len(src.u_rel) else 0.0
        self.battery.update(src.t, load)
        return self.battery

    def _emit_ground(self, mid: int, t_ms: int, t_us: int) -> None:
        """The streams a ground station reads (GLOBAL_POSITION_INT, GPS_RAW_INT, VFR_HUD, HOME_POSITION,
        BATTERY_STATUS, SYS_STATUS): positions from the home point + the local NED offset."""
        mav, src = self.mav, self.source
        if mid == SYS_STATUS:
            b = self._battery_now()
            health = SENSORS_HEALTH if src.commander.ready_to_arm(src.t) else SENSORS_HEALTH & ~PREARM_CHECK
            mav.sys_status_send(SENSORS_PRESENT, SENSORS_ENABLED, health, 140, b.voltage_mv, -1, b.remaining_pct,
                                0, 0, 0, 0, 0, 0)  # fmt: skip
            return
        if mid == BATTERY_STATUS:
            b = self._battery_now()
            cells = [b.voltage_mv] + [65535] * 9
            # id 0, all flight systems, LiPo, temperature unknown, current -1 (not measured)
            mav.battery_status_send(0, 1, 1, 32767, cells, -1, -1, -1, b.remaining_pct, 0, 1, [0] * 4, 0, 0)
            return
        lat0, lon0, alt0 = self.home
        if mid == HOME_POSITION:
            mav.home_position_send(round(lat0 * 1e7), round(lon0 * 1e7), round(alt0 * 1000.0), 0.0, 0.0, 0.0,
                                   [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, t_us)  # fmt: skip
            return
        st = src.estimate
        p, v = vec_ned(st.p), vec_ned(st.v)
        lat, lon, alt = geodetic_from_local_ned(float(p[0]), float(p[1]), float(p[2]), lat0, lon0, alt0)
        ground = math.hypot(float(v[0]), float(v[1]))
        heading = math.degrees(yaw_of(quat_ned(st.q))) % 360.0
        if mid == GLOBAL_POSITION_INT:
            mav.global_position_int_send(t_ms, round(lat * 1e7), round(lon * 1e7), round(alt * 1000.0),
                                         round(-float(p[2]) * 1000.0), _i16(v[0] * 100.0), _i16(v[1] * 100.0),
                                         _i16(v[2] * 100.0), round(heading * 100.0) % 36000)  # fmt: skip
        elif mid == GPS_RAW_INT:
            cog = round(math.degrees(math.atan2(float(v[1]), float(v[0]))) % 360.0 * 100.0) % 36000
            mav.gps_raw_int_send(t_us, 3, round(lat * 1e7), round(lon * 1e7), round(alt * 1000.0), 70, 100,
                                 min(round(ground * 100.0), 65534), cog if ground > 0.2 else 65535, 10,
                                 round(alt * 1000.0), 300, 400, 100, 0, 0)  # fmt: skip
        elif mid == VFR_HUD:
            throttle = round(100.0 * float(np.mean(src.u_rel))) if src.commander.armed else 0
            mav.vfr_hud_send(ground, ground, round(heading) % 360, throttle, alt, -float(v[2]))


def _i16(x: float) -> int:
    return max(-32768, min(32767, round(float(x))))
