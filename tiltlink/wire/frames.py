"""The one module converting between PX4's frames and the paper's frames, for tiltlink's links and the SITL.

PX4: earth north-east-down (NED), body forward-right-down (FRD). The paper: inertial x north, y west, z up
(NWU), body x forward, y left, z up (FLU). Both pairs differ by the same 180 degree rotation about x,
C = diag(1, -1, -1), so every conversion is its own inverse:

- vectors (positions, velocities, accelerations, body rates, torques): (x, y, z) -> (x, -y, -z);
- attitude quaternions (Hamilton, body -> earth, (w, x, y, z)): q' = c q c^-1 with c = (0, 1, 0, 0), which is
  (w, x, -y, -z).

Telemetry is converted once, where it enters (the links' telemetry decoders); set points once, where they leave
(the links' output encoders). Nothing else in tiltlink knows about NED or FRD.

Also here: local NED <-> geodetic about a home point, as PX4's map projection does it (HIL_STATE_QUATERNION and
GLOBAL_POSITION_INT carry latitude and longitude).
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

EARTH_RADIUS_M = 6371000.0
"""Mean earth radius [m] (PX4's CONSTANTS_RADIUS_OF_EARTH)."""


def vec_ned_to_nwu(v: Vec3) -> Vec3:
    """Earth vector NED -> NWU (any unit)."""
    return (v[0], -v[1], -v[2])


def vec_nwu_to_ned(v: Vec3) -> Vec3:
    """Earth vector NWU -> NED (any unit)."""
    return (v[0], -v[1], -v[2])


def body_frd_to_flu(v: Vec3) -> Vec3:
    """Body vector (rate [rad/s], torque [N m], force [N]) FRD -> FLU."""
    return (v[0], -v[1], -v[2])


def body_flu_to_frd(v: Vec3) -> Vec3:
    """Body vector (rate [rad/s], torque [N m], force [N]) FLU -> FRD."""
    return (v[0], -v[1], -v[2])


def rotate_frd_to_ned(q: Quat, v: Vec3) -> Vec3:
    """Body FRD vector -> NED with the Hamilton body->earth quaternion q = (w, x, y, z) (both PX4's frames)."""
    w, x, y, z = q
    vx, vy, vz = v
    # v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (
        vx + 2.0 * (w * cx + y * cz - z * cy),
        vy + 2.0 * (w * cy + z * cx - x * cz),
        vz + 2.0 * (w * cz + x * cy - y * cx),
    )


def quat_ned_frd_to_nwu_flu(q: Quat) -> Quat:
    """Attitude quaternion (w, x, y, z), body FRD -> earth NED, to body FLU -> earth NWU."""
    return (q[0], q[1], -q[2], -q[3])


def quat_nwu_flu_to_ned_frd(q: Quat) -> Quat:
    """Attitude quaternion (w, x, y, z), body FLU -> earth NWU, to body FRD -> earth NED."""
    return (q[0], q[1], -q[2], -q[3])


def geodetic_from_local_ned(
    north: float, east: float, down: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """Local NED [m] about a home point -> (lat [deg], lon [deg], alt [m] above MSL).

    Azimuthal equidistant projection on a sphere, as PX4's map projection uses.
    """
    lat0, lon0 = math.radians(lat0_deg), math.radians(lon0_deg)
    xr, yr = north / EARTH_RADIUS_M, east / EARTH_RADIUS_M
    c = math.hypot(xr, yr)
    if c < 1e-15:
        return lat0_deg, lon0_deg, alt0_m - down
    sin_c, cos_c = math.sin(c), math.cos(c)
    lat = math.asin(cos_c * math.sin(lat0) + xr * sin_c * math.cos(lat0) / c)
    lon = lon0 + math.atan2(yr * sin_c, c * math.cos(lat0) * cos_c - xr * math.sin(lat0) * sin_c)
    return math.degrees(lat), math.degrees(lon), alt0_m - down


def local_ned_from_geodetic(
    lat_deg: float, lon_deg: float, alt_m: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """Inverse of :func:`geodetic_from_local_ned`: (lat [deg], lon [deg], alt [m]) -> local NED [m]."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat0, lon0 = math.radians(lat0_deg), math.radians(lon0_deg)
    cos_d = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * math.cos(lon - lon0)
    cos_d = min(max(cos_d, -1.0), 1.0)
    c = math.acos(cos_d)
    k = c / math.sin(c) if c > 1e-15 else 1.0
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * math.cos(lon - lon0))
    east = k * math.cos(lat) * math.sin(lon - lon0)
    return north * EARTH_RADIUS_M, east * EARTH_RADIUS_M, alt0_m - alt_m


__all__ = [
    "EARTH_RADIUS_M",
    "body_flu_to_frd",
    "body_frd_to_flu",
    "geodetic_from_local_ned",
    "local_ned_from_geodetic",
    "quat_ned_frd_to_nwu_flu",
    "quat_nwu_flu_to_ned_frd",
    "rotate_frd_to_ned",
    "vec_ned_to_nwu",
    "vec_nwu_to_ned",
]
