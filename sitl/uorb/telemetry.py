"""What the SITL publishes on PX4's uORB bridge (Zenoh or uXRCE-DDS), when, and with which values, as PX4 SITL
with SIH does. The rates differ per bridge (:data:`ZENOH_RATES`, :data:`XRCE_RATES`, measured on PX4 main):

- Zenoh: vehicle_odometry and vehicle_local_position 122 Hz, vehicle_attitude and sensor_combined 244 Hz,
  battery_status 97 Hz, vehicle_status 1.9 Hz disarmed / 2.6 Hz armed, vehicle_land_detected 1 Hz, and, only
  when asked (not in PX4's default topic list), vehicle_angular_velocity 244 Hz;
- uXRCE-DDS: vehicle_odometry and sensor_combined 99 Hz, vehicle_attitude, vehicle_local_position and
  vehicle_global_position 50 Hz, vehicle_gps_position 8 Hz, vehicle_status and vehicle_control_mode 2 Hz,
  vehicle_land_detected and battery_status 1 Hz. PX4 sends about 370 datagrams a second in all; the SITL sends
  about 363 of them and leaves out position_setpoint_triplet (5 Hz) and the 1-2 Hz failsafe, estimator and
  timesync status topics.

vehicle_status and vehicle_land_detected also go out at once on every change; vehicle_command_ack on events (the
autopilot). Topics are named by their ROS name (``/fmu/out/vehicle_status``); the bridge picks the layout.

Streams run on the simulated clock; stamps (``timestamp`` = ``timestamp_sample``) are simulated time [us], as
SIH's PX4 stamps them with the simulator's clock. In lockstep (``per_step``) vehicle_odometry and
vehicle_angular_velocity go out once per control period instead, so a lockstep client gets one new sample per
set point. Frames are PX4's: earth NED (origin at the start point), body FRD.

``silent`` topics are never published (their liveliness tokens are the bridge's business): ``vehicle_odometry``
silent is PX4 main's startup race on Zenoh, where the estimator's odometry lands on a uORB instance the bridge
does not read while vehicle_attitude and vehicle_local_position go on; vehicle_attitude then takes odometry's
place in the lockstep per-step streams.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np

from sitl.autopilot.battery import Battery
from sitl.autopilot.common import quat_ned, vec_ned
from sitl.dynamics import State, Vehicle
from sitl.px4 import modes as pm
from sitl.px4.land_detector import LandState
from tiltlink.wire.frames import geodetic_from_local_ned
from tiltlink.wire.uorb import values
from tiltlink.wire.uorb.values import ARMING_STATE_ARMED, ARMING_STATE_DISARMED

__all__ = ["XRCE_RATES", "ZENOH_RATES", "Publish", "Rates", "StatusSource", "UorbTelemetry", "nav_state_of"]

Publish = Callable[[str, dict[str, Any]], None]
"""(ROS topic name, field values) -> None: the bridge encodes and sends it."""


@dataclass(frozen=True)
class Rates:
    """One bridge's publication rates."""

    periodic: Mapping[str, float]
    """ROS topic -> [Hz] of the periodic streams (the ones published)."""
    status_hz: tuple[float, float]
    """vehicle_status [Hz] disarmed, armed."""


ZENOH_RATES = Rates(
    MappingProxyType({
        "/fmu/out/vehicle_odometry": 122.0,
        "/fmu/out/vehicle_attitude": 244.0,
        "/fmu/out/vehicle_angular_velocity": 244.0,
        "/fmu/out/vehicle_local_position": 122.0,
        "/fmu/out/sensor_combined": 244.0,
        "/fmu/out/battery_status": 97.0,
        "/fmu/out/vehicle_land_detected": 1.0,
    }),
    (1.9, 2.6),
)  # fmt: skip
"""PX4 main's Zenoh bridge (SIH, observed)."""
XRCE_RATES = Rates(
    MappingProxyType({
        "/fmu/out/vehicle_odometry": 99.0,
        "/fmu/out/sensor_combined": 99.0,
        "/fmu/out/battery_status": 1.0,
        "/fmu/out/vehicle_attitude": 50.0,
        "/fmu/out/vehicle_local_position": 50.0,
        "/fmu/out/vehicle_global_position": 50.0,
        "/fmu/out/vehicle_gps_position": 8.0,
        "/fmu/out/vehicle_control_mode": 2.0,
        "/fmu/out/vehicle_land_detected": 1.0,
    }),
    (2.0, 2.0),
)  # fmt: skip
"""PX4 main's uXRCE-DDS bridge (SITL, wall clock, observed)."""
SETTLE_S = 0.2
"""[s] of simulated time after start before the vehicle counts as settled (pre_flight_checks_pass)."""
NAV_STATE = {name: values.NAV_STATE[name] for name in ("POSCTL", "AUTO.LOITER", "AUTO.RTL", "OFFBOARD", "AUTO.LAND")}
"""nav_state of the modes this SITL flies (the valid_nav_states_mask it reports)."""
_MASK = sum(1 << n for n in NAV_STATE.values())
_ARM_REASON_EXTERNAL = 4
_DISARM_REASONS = {"external command": 4, "landing": 7, "auto preflight disarming": 8, "failsafe": 3}
_STATUS = "/fmu/out/vehicle_status"
_LAND = "/fmu/out/vehicle_land_detected"


def nav_state_of(mode: pm.Mode) -> int:
    """vehicle_status.nav_state of a PX4 mode (main, sub) this SITL flies."""
    return NAV_STATE.get(pm.mode_name(mode), NAV_STATE["AUTO.LOITER"])


class StatusSource(Protocol):
    """What the telemetry reads from the autopilot (``UorbAutopilot``)."""

    t: float
    """Simulated time [s]."""
    vehicle: Vehicle
    commander: pm.Commander
    sysid: int
    u_rel: np.ndarray
    """Relative rotor thrusts [0..1] of the last step (the battery's load)."""

    @property
    def estimate(self) -> State:
        """The state PX4's estimator reports (what vehicle_odometry, _attitude and _local_position carry)."""

    @property
    def land(self) -> LandState:
        """The land detector's last verdict."""

    @property
    def dist_bottom(self) -> float | None:
        """[m] a valid distance to the ground (a distance sensor), or None."""


class UorbTelemetry:
    """The streams of one autopilot, handed to ``publish`` as field dicts."""

    def __init__(
        self,
        source: StatusSource,
        publish: Publish,
        rates: Rates,
        angular_velocity: bool = False,
        silent: frozenset[str] = frozenset(),
    ) -> None:
        self.source = source
        self.publish = publish
        self.rates = rates
        self.silent = silent
        """Topics never published (a fault: their tokens declared, no sample)."""
        self.per_step = False
        """Lockstep: odometry (and angular velocity) once per control period, not on their schedules."""
        self.per_step_topics = _per_step_topics(silent)
        self.periodic = [name for name in rates.periodic if angular_velocity or "angular" not in name]
        self.battery = Battery()
        self._next: dict[str, float] = dict.fromkeys(self.periodic, 0.0)
        self._next_status = 0.0
        self._last_status: tuple[Any, ...] | None = None
        self._last_landed: bool | None = None
        self._armed_seen = False
        self._landed_seen = True
        self._armed_time = 0
        self._takeoff_time = 0
        self._nav_state_seen: int | None = None
        self._nav_state_time = 0
        self._user_intention = NAV_STATE["AUTO.LOITER"]
        self._last_w: tuple[float, np.ndarray] | None = None

    # -- schedule -------------------------------------------------------------------------------------------
    def update(self) -> None:
        """Publish what is due at the source's simulated time and vehicle_status / land_detected on change."""
        t = self.source.t
        for topic in self.periodic:
            if self.per_step and topic in self.per_step_topics:
                continue
            due = self._next[topic]
            if t + 1e-9 >= due:
                interval = 1.0 / self.rates.periodic[topic]
                self._next[topic] = due + interval if due + interval > t else t + interval
                self.emit(topic)
        self.update_status()

    def update_status(self) -> None:
        """vehicle_status when due or changed; vehicle_land_detected when landed changed."""
        src = self.source
        t, cm = src.t, src.commander
        self._track()
        key = (cm.armed, cm.mode, cm.failsafe_active, self._preflight_ok())
        if key != self._last_status or t + 1e-9 >= self._next_status:
            self._next_status = t + 1.0 / self.rates.status_hz[cm.armed]
            self._last_status = key
            self.publish(_STATUS, self.status_fields())
        if self.source.land.landed != self._last_landed:
            self.emit(_LAND)

    def emit_status(self) -> None:
        """Publish vehicle_status now (the lockstep keep-alive while the clock stands still)."""
        self.publish(_STATUS, self.status_fields())

    def emit_step(self) -> None:
        """Lockstep: the per-step streams, once for the control period just simulated."""
        for topic in self.periodic:
            if topic in self.per_step_topics:
                self.emit(topic)

    def emit(self, topic: str) -> None:
        """Publish one message of ``topic`` now (nothing for a silent one)."""
        if topic in self.silent:
            return
        build = {
            "/fmu/out/vehicle_odometry": self.odometry_fields,
            "/fmu/out/vehicle_attitude": self.attitude_fields,
            "/fmu/out/vehicle_angular_velocity": self.angular_velocity_fields,
            "/fmu/out/vehicle_local_position": self.local_position_fields,
            "/fmu/out/vehicle_land_detected": self.land_detected_fields,
            "/fmu/out/vehicle_status": self.status_fields,
            "/fmu/out/sensor_combined": self.sensor_combined_fields,
            "/fmu/out/battery_status": self.battery_status_fields,
            "/fmu/out/vehicle_global_position": self.global_position_fields,
            "/fmu/out/vehicle_gps_position": self.gps_fields,
            "/fmu/out/vehicle_control_mode": self.control_mode_fields,
        }[topic]
        self.publish(topic, build())

    # -- the messages ---------------------------------------------------------------------------------------
    def _stamp(self) -> int:
        return round(self.source.t * 1e6)

    def odometry_fields(self) -> dict[str, Any]:
        st = self.source.estimate
        t_us = self._stamp()
        return {
            "timestamp": t_us,
            "timestamp_sample": t_us,
            "pose_frame": 1,
            "position": tuple(vec_ned(st.p)),
            "q": tuple(quat_ned(st.q)),
            "velocity_frame": 1,
            "velocity": tuple(vec_ned(st.v)),
            "angular_velocity": tuple(vec_ned(st.w)),
            "position_variance": (1e-4, 1e-4, 1e-4),
            "orientation_variance": (1e-6, 1e-6, 1e-6),
            "velocity_variance": (1e-4, 1e-4, 1e-4),
            "reset_counter": 0,
            "quality": 0,
        }

    def attitude_fields(self) -> dict[str, Any]:
        t_us = self._stamp()
        q = quat_ned(self.source.estimate.q)
        return {"timestamp": t_us, "timestamp_sample": t_us, "q": tuple(q), "delta_q_reset": (0.0,) * 4,
                "quat_reset_counter": 0}  # fmt: skip

    def angular_velocity_fields(self) -> dict[str, Any]:
        t = self.source.t
        w = vec_ned(self.source.estimate.w)
        last = self._last_w
        deriv = (w - last[1]) / (t - last[0]) if last is not None and t > last[0] else np.zeros(3)
        self._last_w = (t, w)
        t_us = self._stamp()
        return {"timestamp": t_us, "timestamp_sample": t_us, "xyz": tuple(w), "xyz_derivative": tuple(deriv)}

    def local_position_fields(self) -> dict[str, Any]:
        """vehicle_local_position as EKF2 fills it on SIH: all valid, the origin at the start point; the
        distance to the ground valid only with a distance sensor (``source.dist_bottom``)."""
        src = self.source
        st = src.estimate
        t_us = self._stamp()
        p, v = vec_ned(st.p), vec_ned(st.v)
        q = quat_ned(st.q)
        heading = math.atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] ** 2 + q[3] ** 2))
        dist = src.dist_bottom
        return {
            "timestamp": t_us, "timestamp_sample": t_us, "xy_valid": True, "z_valid": True, "v_xy_valid": True,
            "v_z_valid": True, "x": float(p[0]), "y": float(p[1]), "z": float(p[2]), "vx": float(v[0]),
            "vy": float(v[1]), "vz": float(v[2]), "z_deriv": float(v[2]), "heading": heading,
            "heading_good_for_control": True, "dist_bottom_valid": dist is not None,
            "dist_bottom": 0.0 if dist is None else dist, "dist_bottom_sensor_bitfield": 0 if dist is None else 1,
            "eph": 0.01, "epv": 0.01, "evh": 0.01, "evv": 0.01, "vxy_max": math.inf, "vz_max": math.inf,
            "hagl_min": math.inf, "hagl_max": math.inf, "hagl_max_z": math.inf, "hagl_max_xy": math.inf,
        }  # fmt: skip

    def sensor_combined_fields(self) -> dict[str, Any]:
        """sensor_combined: the ideal IMU (body rates and specific force, FRD) over one sample period."""
        src = self.source
        interval_us = round(1e6 / self.rates.periodic["/fmu/out/sensor_combined"])
        gyro = vec_ned(src.vehicle.state.w)
        accel = vec_ned(np.asarray(src.vehicle.true_specific_force()))
        return {
            "timestamp": self._stamp(), "gyro_rad": tuple(float(x) for x in gyro), "gyro_integral_dt": interval_us,
            "accelerometer_timestamp_relative": 0, "accelerometer_m_s2": tuple(float(x) for x in accel),
            "accelerometer_integral_dt": interval_us,
        }  # fmt: skip

    def battery_status_fields(self) -> dict[str, Any]:
        """battery_status as SIH's simulated battery fills it (sitl.autopilot.battery: 4S, 16.2 V full, current
        not measured), drained by the mean rotor thrust while armed."""
        src = self.source
        u_rel = src.u_rel
        load = float(np.mean(u_rel)) if src.commander.armed and len(u_rel) else 0.0
        b = self.battery
        b.update(src.t, load)
        volts = b.voltage_mv * 1e-3
        return {
            "timestamp": self._stamp(), "connected": True, "voltage_v": volts, "current_a": -1.0,
            "current_average_a": -1.0, "discharged_mah": -1.0, "remaining": b.charge, "scale": 1.0,
            "time_remaining_s": math.nan, "temperature": math.nan, "cell_count": 4, "source": 0, "id": 1,
            "voltage_cell_v": (volts / 4,) * 4 + (0.0,) * 10, "nominal_voltage": 14.8, "warning": 0,
        }  # fmt: skip

    def _geodetic(self, p: np.ndarray) -> tuple[float, float, float]:
        """(lat [deg], lon [deg], alt AMSL [m]) of a position [m] in the inertial frame (z up) about home."""
        sim = self.source.vehicle.params.sim
        n, e, d = vec_ned(p)
        return geodetic_from_local_ned(float(n), float(e), float(d), sim.home_lat_deg, sim.home_lon_deg, sim.home_alt_m)

    def global_position_fields(self) -> dict[str, Any]:
        """vehicle_global_position: the estimate about the home point, valid (EKF2 with SIH's GPS)."""
        t_us = self._stamp()
        lat, lon, alt = self._geodetic(self.source.estimate.p)
        return {
            "timestamp": t_us, "timestamp_sample": t_us, "lat": lat, "lon": lon, "alt": alt, "alt_ellipsoid": alt,
            "lat_lon_valid": True, "alt_valid": True, "eph": 0.01, "epv": 0.01, "terrain_alt": math.nan,
        }  # fmt: skip

    def gps_fields(self) -> dict[str, Any]:
        """vehicle_gps_position (SensorGps) from the true state, as SIH's GPS gives it: a 3D fix, 10 satellites.
        Both position encodings are set (int32 1e-7 deg / mm up to v1.14, float64 deg / m since v1.15)."""
        t_us = self._stamp()
        st = self.source.vehicle.state
        lat, lon, alt = self._geodetic(st.p)
        vn, ve, vd = (float(x) for x in vec_ned(st.v))
        return {
            "timestamp": t_us, "timestamp_sample": t_us, "device_id": 0xA00001, "lat": round(lat * 1e7),
            "lon": round(lon * 1e7), "alt": round(alt * 1e3), "alt_ellipsoid": round(alt * 1e3),
            "latitude_deg": lat, "longitude_deg": lon, "altitude_msl_m": alt, "altitude_ellipsoid_m": alt,
            "s_variance_m_s": 0.25, "c_variance_rad": 0.1, "fix_type": 3, "eph": 0.9, "epv": 1.78, "hdop": 0.7,
            "vdop": 1.1, "vel_m_s": math.hypot(vn, ve), "vel_n_m_s": vn, "vel_e_m_s": ve, "vel_d_m_s": vd,
            "cog_rad": math.atan2(ve, vn), "vel_ned_valid": True, "satellites_used": 10, "heading": math.nan,
            "heading_offset": math.nan, "heading_accuracy": math.nan,
        }  # fmt: skip

    def control_mode_fields(self) -> dict[str, Any]:
        """vehicle_control_mode, sketched: armed, OFFBOARD, auto and PX4's position control from the mode; the
        controller flags all on. Which loops an offboard_control_mode turns off is not modelled (tiltlink does not
        read this topic; it is here because PX4 sends it)."""
        cm = self.source.commander
        nav_state = nav_state_of(cm.mode)
        offboard = nav_state == values.NAV_STATE_OFFBOARD
        return {
            "timestamp": self._stamp(), "flag_armed": bool(cm.armed),
            "flag_multicopter_position_control_enabled": not offboard, "flag_control_manual_enabled": False,
            "flag_control_auto_enabled": not offboard and nav_state != values.NAV_STATE_POSCTL,
            "flag_control_offboard_enabled": offboard, "flag_control_position_enabled": True,
            "flag_control_velocity_enabled": True, "flag_control_altitude_enabled": True,
            "flag_control_climb_rate_enabled": True, "flag_control_acceleration_enabled": True,
            "flag_control_attitude_enabled": True, "flag_control_rates_enabled": True,
            "flag_control_allocation_enabled": True,
        }  # fmt: skip

    def land_detected_fields(self) -> dict[str, Any]:
        """vehicle_land_detected from the autopilot's land detector (sitl.px4.land_detector)."""
        s = self.source.land
        self._last_landed = s.landed
        return {
            "timestamp": self._stamp(),
            "freefall": False,
            "ground_contact": s.ground_contact,
            "maybe_landed": s.maybe_landed,
            "landed": s.landed,
            "in_ground_effect": s.in_descend,
            "in_descend": s.in_descend,
            "has_low_throttle": s.has_low_throttle,
            "vertical_movement": s.vertical_movement,
            "horizontal_movement": s.horizontal_movement,
            "rotational_movement": s.rotational_movement,
            "close_to_ground_or_skipped_check": s.close_to_ground_or_skipped_check,
            "at_rest": s.landed and not (s.vertical_movement or s.horizontal_movement or s.rotational_movement),
        }

    def _preflight_ok(self) -> bool:
        src = self.source
        return src.t >= SETTLE_S and src.commander.ready_to_arm(src.t)

    def _track(self) -> None:
        """Note the times of arming, take-off and the last nav_state change, and the user's mode."""
        src = self.source
        cm = src.commander
        t_us = self._stamp()
        nav_state = nav_state_of(cm.mode)
        if nav_state != self._nav_state_seen:
            self._nav_state_seen, self._nav_state_time = nav_state, t_us if self._nav_state_seen is not None else 0
        if not cm.failsafe_active:
            self._user_intention = nav_state
        if cm.armed and not self._armed_seen:
            self._armed_time, self._takeoff_time = t_us, 0
        self._armed_seen = cm.armed
        landed = src.land.landed
        if cm.armed and not landed and self._landed_seen:
            self._takeoff_time = t_us
        self._landed_seen = landed

    def status_fields(self) -> dict[str, Any]:
        src = self.source
        cm = src.commander
        self._track()
        t_us = self._stamp()
        nav_state = nav_state_of(cm.mode)
        return {
            "timestamp": t_us,
            "armed_time": self._armed_time if cm.armed else 0,
            "takeoff_time": self._takeoff_time if cm.armed else 0,
            "arming_state": ARMING_STATE_ARMED if cm.armed else ARMING_STATE_DISARMED,
            "latest_arming_reason": _ARM_REASON_EXTERNAL if self._armed_time else 0,
            "latest_disarming_reason": _DISARM_REASONS.get(cm.disarm_reason, 0),
            "nav_state_timestamp": self._nav_state_time,
            "nav_state_user_intention": self._user_intention,
            "nav_state": nav_state,
            "executor_in_charge": 0,
            "nav_state_display": nav_state,
            "valid_nav_states_mask": _MASK,
            "can_set_nav_states_mask": _MASK,
            "failure_detector_status": 0,
            "hil_state": 0,
            "vehicle_type": 1,  # rotary wing
            "failsafe": cm.failsafe_active,
            "failsafe_and_user_took_over": False,
            "failsafe_defer_state": 0,
            "gcs_connection_lost": True,  # no MAVLink ground station on this link, as PX4 SITL reports it
            "gcs_connection_lost_counter": 0,
            "high_latency_data_link_lost": False,
            "is_vtol": False,
            "is_vtol_tailsitter": False,
            "in_transition_mode": False,
            "in_transition_to_fw": False,
            "system_type": 2,  # MAV_TYPE_QUADROTOR
            "system_id": src.sysid,
            "component_id": 1,
            "safety_button_available": True,
            "safety_off": True,
            "power_input_valid": True,
            "pre_flight_checks_pass": self._preflight_ok(),
        }


_PER_STEP = frozenset(("/fmu/out/vehicle_odometry", "/fmu/out/vehicle_angular_velocity"))


def _per_step_topics(silent: frozenset[str]) -> frozenset[str]:
    """The lockstep per-step streams: odometry and angular velocity, vehicle_attitude in a silent odometry's
    place (so a lockstep client still gets one pose sample per set point)."""
    if "/fmu/out/vehicle_odometry" in silent:
        return (_PER_STEP | {"/fmu/out/vehicle_attitude"}) - silent
    return _PER_STEP
