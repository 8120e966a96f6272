"""PX4's simulator protocol, message by message: what the SITL sends (HIL_SENSOR, HIL_STATE_QUATERNION,
HEARTBEAT) and how it reads HIL_ACTUATOR_CONTROLS. Pure functions of the vehicle; no sockets here.

All outgoing quantities are in PX4's frames (earth NED, body FRD) and MAVLink's units.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from sitl import sensors
from sitl.config import VehicleParams
from sitl.dynamics import Vehicle, thrust_from_command
from tiltlink.wire.frames import geodetic_from_local_ned
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.mavlink_framing import FramePacker

__all__ = [
    "SENSOR_FIELDS",
    "SENSOR_FRAME",
    "SIM_COMPONENT_ID",
    "SIM_SYSTEM_ID",
    "STATE_FRAME",
    "Controls",
    "decode_controls",
    "heartbeat_msg",
    "hil_sensor_msg",
    "hil_state_msg",
]

SIM_SYSTEM_ID = 1
"""The simulator's MAVLink system id (PX4's Gazebo plugin sends as system 1, component 200)."""
SIM_COMPONENT_ID = 200
SENSOR_FIELDS = 0x7 | 0x38 | 0x1C0 | 0x1A00
"""HIL_SENSOR.fields_updated: accel, gyro, mag and baro (abs pressure, pressure alt, temperature)."""
MAV_MODE_FLAG_SAFETY_ARMED = 128
SENSOR_FRAME = FramePacker(mavlink.MAVLINK_MSG_ID_HIL_SENSOR)
"""HIL_SENSOR framed from :func:`hil_sensor_values` (the simulator's hot path; the same bytes as pymavlink)."""
STATE_FRAME = FramePacker(mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION)
"""HIL_STATE_QUATERNION framed from :func:`hil_state_values`."""


def _i16(x: float) -> int:
    """Round into int16 (saturating; NaN -> 0) so an extreme state can never break packing."""
    if not math.isfinite(x):
        return 0
    return max(-32768, min(32767, round(x)))


def _u16(x: float) -> int:
    return 0 if not math.isfinite(x) else max(0, min(65535, round(x)))


def _i32(x: float) -> int:
    return 0 if not math.isfinite(x) else max(-(2**31), min(2**31 - 1, round(x)))


def hil_sensor_values(vehicle: Vehicle, time_usec: int) -> tuple:
    """HIL_SENSOR's payload in wire order (``<Q 13f I B``), for ``FramePacker``: see ``hil_sensor_msg``.

    Reads the vehicle's flat state (``Vehicle.values``) instead of building ``Vehicle.state`` arrays.
    """
    acc, gyr = vehicle.imu_values()
    s = vehicle.values
    alt = vehicle.params.sim.home_alt_m + s[2]
    mag = sensors.rotate_to_body((s[6], s[7], -s[8], -s[9]), sensors.MAG_FIELD_NED_GAUSS)  # q body FRD -> NED
    pressure_hpa, temp_c = sensors.baro_from_altitude(alt)
    return (
        time_usec, acc[0], -acc[1], -acc[2], gyr[0], -gyr[1], -gyr[2],
        mag[0], mag[1], mag[2], pressure_hpa, 0.0, alt, temp_c, SENSOR_FIELDS, 0,
    )  # fmt: skip


def hil_sensor_msg(vehicle: Vehicle, time_usec: int) -> mavlink.MAVLink_hil_sensor_message:
    """IMU (configured noise/bias), magnetometer and barometer, body FRD, PX4 units (m/s^2, rad/s, G, hPa)."""
    return mavlink.MAVLink_hil_sensor_message(*hil_sensor_values(vehicle, time_usec))


def hil_state_values(vehicle: Vehicle, time_usec: int) -> tuple:
    """HIL_STATE_QUATERNION's payload in wire order (``<Q 4f 3f 3i 3h 2H 3h``): see ``hil_state_msg``.

    Reads the vehicle's flat state (``Vehicle.values``) instead of building ``Vehicle.state`` arrays.
    """
    s = vehicle.values
    sp = vehicle.params.sim
    q = (s[6], s[7], s[8], s[9])
    n, e, d = s[0], -s[1], -s[2]
    lat, lon, alt = geodetic_from_local_ned(n, e, d, sp.home_lat_deg, sp.home_lon_deg, sp.home_alt_m)
    vn, ve, vd = s[3], -s[4], -s[5]
    # kinematic acceleration in the body = specific force + gravity expressed in the body
    f_b = vehicle.true_specific_force()
    g_b = sensors.rotate_to_body(q, (0.0, 0.0, -vehicle.params.gravity))
    acc_x, acc_y, acc_z = f_b[0] + g_b[0], -(f_b[1] + g_b[1]), -(f_b[2] + g_b[2])
    wx, wy, wz = vehicle.wind.at(vehicle.t)
    air = (vn - wx, ve + wy, vd + wz)
    airspeed = _u16(math.sqrt(air[0] ** 2 + air[1] ** 2 + air[2] ** 2) * 100.0)
    return (
        time_usec, s[6], s[7], -s[8], -s[9], s[10], -s[11], -s[12],
        _i32(lat * 1e7), _i32(lon * 1e7), _i32(alt * 1000.0),
        _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0),
        airspeed, airspeed,
        _i16(acc_x * 1000.0), _i16(acc_y * 1000.0), _i16(acc_z * 1000.0),
    )  # fmt: skip


def hil_state_msg(vehicle: Vehicle, time_usec: int) -> mavlink.MAVLink_hil_state_quaternion_message:
    """Ground truth: q body FRD -> NED, FRD rates [rad/s], lat/lon [degE7], alt [mm], NED velocity [cm/s],
    air speed [cm/s] (|v - wind|, no pitot model), body FRD kinematic acceleration [mm/s^2] (what PX4's
    simulators put in xacc..zacc, although the spec says mG)."""
    t = hil_state_values(vehicle, time_usec)
    return mavlink.MAVLink_hil_state_quaternion_message(t[0], list(t[1:5]), *t[5:])


def heartbeat_msg() -> mavlink.MAVLink_heartbeat_message:
    """A simulator's heartbeat: quadrotor, no autopilot."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
    )


@dataclass(frozen=True)
class Controls:
    """One decoded HIL_ACTUATOR_CONTROLS: rotor thrusts [N] and what was wrong with the input."""

    thrusts: tuple[float, ...]
    armed: bool
    non_finite: int
    """Motor channels that were NaN/inf (NaN and -inf: stopped; +inf: u_max)."""
    out_of_range: int
    """Finite motor channels outside 0..1 (below: stopped; above: u_max)."""


def decode_controls(controls: Sequence[float], mode: int, params: VehicleParams) -> Controls:
    """Map HIL_ACTUATOR_CONTROLS.controls[0:n] (motors 0..1) to rotor thrusts [N] via the thrust curve.

    Without the armed flag (mode bit 128) every rotor is stopped, as PX4's simulators do. One pass over the
    channels (it was three generator passes plus a copy of the message's list).
    """
    n = params.n_rotors
    raw = [float(c) for c in controls[:n]]
    if len(raw) < n:
        raw += [0.0] * (n - len(raw))
    non_finite = out_of_range = 0
    isfinite = math.isfinite
    for c in raw:
        if not isfinite(c):
            non_finite += 1
        elif not 0.0 <= c <= 1.0:
            out_of_range += 1
    armed = bool(int(mode) & MAV_MODE_FLAG_SAFETY_ARMED)
    thrusts = tuple([thrust_from_command(c, params) for c in raw]) if armed else (0.0,) * n
    return Controls(thrusts, armed, non_finite, out_of_range)
