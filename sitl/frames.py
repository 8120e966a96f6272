"""The SITL's own frame conversions: PX4's NED/FRD <-> the internal (paper) NWU/FLU, and local <-> geodetic.

PX4: earth north-east-down, body forward-right-down. Internal: world north-west-up, body forward-left-up.
The two are related by a 180 deg rotation about x (the same for earth and body), so:
vectors (x, y, z) -> (x, -y, -z); quaternions (w, x, y, z) -> (w, x, -y, -z); both are involutions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = [
    "EARTH_RADIUS_M",
    "MAG_FIELD_NED_GAUSS",
    "baro_from_altitude",
    "flip",
    "flip_quat",
    "geodetic_from_local_ned",
    "local_ned_from_geodetic",
    "rotate_to_body",
]

EARTH_RADIUS_M = 6371000.0
"""Mean earth radius [m] (PX4's CONSTANTS_RADIUS_OF_EARTH)."""
MAG_FIELD_NED_GAUSS = (0.2178, 0.0099, 0.4277)
"""Approximate earth magnetic field at PX4's default home (Zurich) [gauss], NED: 0.48 G, 63 deg dip."""


def flip(v: Sequence[float]) -> tuple[float, float, float]:
    """NED <-> NWU (or FRD <-> FLU) for a 3-vector: (x, -y, -z)."""
    return float(v[0]), -float(v[1]), -float(v[2])


def flip_quat(q: Sequence[float]) -> tuple[float, float, float, float]:
    """Body FRD -> NED <-> body FLU -> NWU for a Hamilton quaternion (w, x, y, z): (w, x, -y, -z)."""
    return float(q[0]), float(q[1]), -float(q[2]), -float(q[3])


def rotate_to_body(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """R(q)^T v: a world vector expressed in the body frame, q = Hamilton (w, x, y, z) body -> world."""
    qw, qx, qy, qz = (float(c) for c in q)
    x, y, z = (float(c) for c in v)
    return (
        (1 - 2 * (qy * qy + qz * qz)) * x + 2 * (qx * qy + qw * qz) * y + 2 * (qx * qz - qw * qy) * z,
        2 * (qx * qy - qw * qz) * x + (1 - 2 * (qx * qx + qz * qz)) * y + 2 * (qy * qz + qw * qx) * z,
        2 * (qx * qz + qw * qy) * x + 2 * (qy * qz - qw * qx) * y + (1 - 2 * (qx * qx + qy * qy)) * z,
    )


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


def baro_from_altitude(alt_m: float) -> tuple[float, float]:
    """International standard atmosphere: altitude above MSL [m] -> (pressure [hPa], temperature [degC])."""
    t_k = 288.15 - 0.0065 * alt_m
    pressure_pa = 101325.0 * (max(t_k, 1.0) / 288.15) ** 5.25588
    return pressure_pa / 100.0, t_k - 273.15
