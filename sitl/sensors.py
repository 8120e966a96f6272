"""IMU noise and wind for the SITL vehicle (seeded, reproducible, off unless the vehicle's [sim] table sets them),
the magnetometer's earth field and the barometer's standard atmosphere.

Frames are the paper's (body x forward, y left, z up; inertial x north, y west, z up) unless a name says NED.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from sitl.config import SimParams

__all__ = ["MAG_FIELD_NED_GAUSS", "ImuNoise", "Wind", "baro_from_altitude", "rotate_to_body"]

MAG_FIELD_NED_GAUSS = (0.2178, 0.0099, 0.4277)
"""Approximate earth magnetic field at PX4's default home (Zurich) [gauss], NED: 0.48 G, 63 deg dip."""


def rotate_to_body(q: Sequence[float], v: Sequence[float]) -> tuple[float, float, float]:
    """R(q)^T v: a world vector expressed in the body frame, q = Hamilton (w, x, y, z) body -> world."""
    qw, qx, qy, qz = (float(c) for c in q)
    x, y, z = (float(c) for c in v)
    return (
        (1 - 2 * (qy * qy + qz * qz)) * x + 2 * (qx * qy + qw * qz) * y + 2 * (qx * qz - qw * qy) * z,
        2 * (qx * qy - qw * qz) * x + (1 - 2 * (qx * qx + qz * qz)) * y + 2 * (qy * qz + qw * qx) * z,
        2 * (qx * qz + qw * qy) * x + 2 * (qy * qz - qw * qx) * y + (1 - 2 * (qx * qx + qy * qy)) * z,
    )


def baro_from_altitude(alt_m: float) -> tuple[float, float]:
    """International standard atmosphere: altitude above MSL [m] -> (pressure [hPa], temperature [degC])."""
    t_k = 288.15 - 0.0065 * alt_m
    pressure_pa = 101325.0 * (max(t_k, 1.0) / 288.15) ** 5.25588
    return pressure_pa / 100.0, t_k - 273.15


class Wind:
    """Constant wind plus a sinusoidal gust per inertial axis with a seeded phase [m/s].

    ``w(t)_i = wind_i + A sin(2 pi t / T + phi_i)``, phi_i drawn once from the seed. Evaluated by the
    dynamics at every RK4 stage; it only acts through the linear drag.
    """

    def __init__(self, sim: SimParams, seed: int | None = None) -> None:
        self.base = tuple(float(x) for x in sim.wind)
        self.amplitude = float(sim.gust_amplitude)
        self.omega = 2.0 * math.pi / sim.gust_period if sim.gust_amplitude > 0.0 else 0.0
        rng = np.random.default_rng([sim.seed if seed is None else seed, 1])
        self.phase = tuple(float(x) for x in rng.uniform(0.0, 2.0 * math.pi, 3))
        self.gusty = self.amplitude > 0.0

    @property
    def steady(self) -> bool:
        """True when the wind does not depend on time."""
        return not self.gusty

    def at(self, t: float) -> tuple[float, float, float]:
        """Wind velocity [m/s] in the inertial frame at time t [s]."""
        bx, by, bz = self.base
        if not self.gusty:
            return bx, by, bz
        a, om = self.amplitude, self.omega * t
        px, py, pz = self.phase
        return bx + a * math.sin(om + px), by + a * math.sin(om + py), bz + a * math.sin(om + pz)


class ImuNoise:
    """White noise and constant bias on the accelerometer [m/s^2] and gyro [rad/s], seeded.

    A sample that covers an interval T [s] (the time since the previous sample) has per-axis standard
    deviation ``density / sqrt(T)``, as an integrating IMU would.
    """

    def __init__(self, sim: SimParams, seed: int | None = None) -> None:
        self.accel_density = float(sim.accel_noise_density)
        self.gyro_density = float(sim.gyro_noise_density)
        self.accel_bias = tuple(float(x) for x in sim.accel_bias)
        self.gyro_bias = tuple(float(x) for x in sim.gyro_bias)
        self.rng = np.random.default_rng([sim.seed if seed is None else seed, 2])
        self.noisy = self.accel_density > 0.0 or self.gyro_density > 0.0

    def apply(
        self, accel: tuple[float, float, float], gyro: tuple[float, float, float], interval: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Add bias and noise to true specific force [m/s^2] and rate [rad/s] for a sample over ``interval`` [s]."""
        a = np.add(accel, self.accel_bias)
        g = np.add(gyro, self.gyro_bias)
        if self.noisy:
            n = self.rng.standard_normal(6) / math.sqrt(interval)
            a += self.accel_density * n[:3]
            g += self.gyro_density * n[3:]
        return a, g

    def apply_floats(
        self, accel: tuple[float, float, float], gyro: tuple[float, float, float], interval: float
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """:meth:`apply` on Python floats, returning tuples: the same RNG draws and the same float64 operations,
        so the same numbers bit for bit (tested), without numpy's per-call overhead on 3-vectors (the SITL's
        per-step HIL_SENSOR path)."""
        ab, gb = self.accel_bias, self.gyro_bias
        ax, ay, az = accel[0] + ab[0], accel[1] + ab[1], accel[2] + ab[2]
        gx, gy, gz = gyro[0] + gb[0], gyro[1] + gb[1], gyro[2] + gb[2]
        if self.noisy:
            n = (self.rng.standard_normal(6) / math.sqrt(interval)).tolist()
            da, dg = self.accel_density, self.gyro_density
            ax, ay, az = ax + da * n[0], ay + da * n[1], az + da * n[2]
            gx, gy, gz = gx + dg * n[3], gy + dg * n[4], gz + dg * n[5]
        return (ax, ay, az), (gx, gy, gz)
