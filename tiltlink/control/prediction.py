"""Bring a position/velocity sample forward to the attitude sample's time.

An autopilot publishes its position estimate slower than its attitude (PX4's EKF: at most about 120 Hz, the
bridge asks for 100 Hz under a 250 Hz loop), so the newest position sample a cycle flies on is up to one position
interval older than its attitude. Held as is, the velocity lags by that interval during hard accelerations
(10 ms x 10 m/s^2 = 0.1 m/s) and steps every second or third cycle; with PX4's rate loop under the law
(``--output rates``) that is enough to turn the 2 m / 135 deg step into a ~1 Hz limit cycle at 50-80 deg of
tilt. The prediction integrates the acceleration the last applied collective thrust gives along the body z axis
of the attitude sample, (f / m) R e3 - g e3, over the lag: exact for a constant thrust and attitude, and what
the position loop (48) assumes the vehicle does between samples.
"""

from __future__ import annotations

from tiltlink.control.quat import Quat, Vec3


def thrust_acceleration(q: Quat, f: float, mass: float, gravity: float) -> Vec3:
    """World acceleration [m/s^2] (z up) of collective thrust ``f`` [N] along the body z axis of ``q`` (body to
    world), gravity included."""
    w, x, y, z = q
    k = f / mass
    return (k * 2.0 * (x * z + w * y), k * 2.0 * (y * z - w * x), k * (1.0 - 2.0 * (x * x + y * y)) - gravity)


def predict_translation(p: Vec3, v: Vec3, a: Vec3, lag: float) -> tuple[Vec3, Vec3]:
    """Position [m] and velocity [m/s] ``lag`` [s] after (``p``, ``v``) at constant acceleration ``a``."""
    h = 0.5 * lag * lag
    return (
        (p[0] + v[0] * lag + a[0] * h, p[1] + v[1] * lag + a[1] * h, p[2] + v[2] * lag + a[2] * h),
        (v[0] + a[0] * lag, v[1] + a[1] * lag, v[2] + a[2] * lag),
    )


__all__ = ["predict_translation", "thrust_acceleration"]
