"""IMU noise and wind for the SITL vehicle: seeded, reproducible, off unless the vehicle's [sim] table sets them.

Frames are the paper's: body x forward, y left, z up; inertial x north, y west, z up.
"""

from __future__ import annotations

import math

import numpy as np

from sitl.config import SimParams

__all__ = ["ImuNoise", "Wind"]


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
