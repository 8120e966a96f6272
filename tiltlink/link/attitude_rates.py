"""Body rates from successive attitude samples, for a PX4 that publishes neither ``vehicle_angular_velocity`` nor
``vehicle_odometry``'s rates (PX4 main over Zenoh can leave vehicle_odometry silent).

The rotation from one sample to the next, dq = q0^-1 q1 (Hamilton, body -> earth), is a rotation about a body
axis; at a constant rate over dt it is angle / dt about that axis (:func:`rates_between`). Works in any one pair
of frames: PX4's quaternions (body FRD -> NED) give body FRD rates, which the telemetry state converts like any
other rates. The difference is the mean rate over the interval, so it lags the gyro by half a sample (2 ms at
vehicle_attitude's 244 Hz); :class:`DifferencedRates` also low-passes it (first order, 40 Hz by default, about
PX4's own gyro filter, IMU_GYRO_CUTOFF), which adds about 1 / (2 pi f_c) = 4 ms. Pure: no clock, no I/O.
"""

from __future__ import annotations

import math

from tiltlink.wire.frames import Quat, Vec3

__all__ = ["DEFAULT_CUTOFF_HZ", "MAX_GAP_S", "DifferencedRates", "rates_between"]

DEFAULT_CUTOFF_HZ = 40.0
"""[Hz] the low-pass cutoff of :class:`DifferencedRates` (PX4's IMU_GYRO_CUTOFF default is 40 Hz)."""
MAX_GAP_S = 0.05
"""[s] samples further apart than this are not differenced (the filter starts again)."""


def rates_between(q0: Quat, q1: Quat, dt: float) -> Vec3:
    """The constant body rates [rad/s] that turn attitude ``q0`` into ``q1`` in ``dt`` [s] > 0.

    ``q0``, ``q1``: unit Hamilton quaternions (w, x, y, z), body -> earth. dq = q0^-1 q1 is the body-frame
    increment; the shorter of its two ways is taken (q and -q are the same attitude).
    """
    w0, x0, y0, z0 = q0
    w1, x1, y1, z1 = q1
    # conj(q0) * q1 (Hamilton)
    w = w0 * w1 + x0 * x1 + y0 * y1 + z0 * z1
    x = w0 * x1 - x0 * w1 - y0 * z1 + z0 * y1
    y = w0 * y1 + x0 * z1 - y0 * w1 - z0 * x1
    z = w0 * z1 - x0 * y1 + y0 * x1 - z0 * w1
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return (0.0, 0.0, 0.0)
    k = 2.0 * math.atan2(s, w) / (s * dt)  # angle / (|v| dt): the axis times angle / dt
    return (x * k, y * k, z * k)


class DifferencedRates:
    """Low-passed body rates from a stream of attitude samples (see the module docstring).

    ``update(t, q, reset_counter)`` takes one sample (message time [s], quaternion, the estimator's
    quat_reset_counter) and returns the filtered rates, or None until two samples less than ``max_gap`` apart
    have been seen since the start, a gap or a reset of the estimator's attitude (which is a jump, not a rotation).
    """

    __slots__ = ("_q", "_reset", "_t", "cutoff_hz", "max_gap", "rates")

    def __init__(self, cutoff_hz: float = DEFAULT_CUTOFF_HZ, max_gap: float = MAX_GAP_S) -> None:
        self.cutoff_hz = float(cutoff_hz)
        self.max_gap = float(max_gap)
        self.rates: Vec3 | None = None
        """The newest filtered rates [rad/s] (None: none yet)."""
        self._t = -math.inf
        self._q: Quat = (1.0, 0.0, 0.0, 0.0)
        self._reset = -1

    def update(self, t: float, q: Quat, reset_counter: int = 0) -> Vec3 | None:
        dt = t - self._t
        if dt <= 0.0:
            return self.rates  # the same sample again, or an older one: nothing new
        q_prev, continuous = self._q, dt <= self.max_gap and reset_counter == self._reset
        self._t, self._q, self._reset = t, q, reset_counter
        if not continuous:
            self.rates = None
            return None
        raw = rates_between(q_prev, q, dt)
        if not math.isfinite(raw[0] + raw[1] + raw[2]):
            self.rates = None
            return None
        prev = self.rates
        if prev is None:
            self.rates = raw
        else:
            a = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * dt)
            self.rates = (prev[0] + a * (raw[0] - prev[0]), prev[1] + a * (raw[1] - prev[1]),
                          prev[2] + a * (raw[2] - prev[2]))  # fmt: skip
        return self.rates
