"""The one module converting between PX4's frames and the paper's frames.

PX4: earth north-east-down (NED), body forward-right-down (FRD). The paper: inertial x north, y west, z up
(NWU), body x forward, y left, z up (FLU). Both pairs differ by the same 180 degree rotation about x,
C = diag(1, -1, -1), so every conversion is its own inverse:

- vectors (positions, velocities, accelerations, body rates, torques): (x, y, z) -> (x, -y, -z);
- attitude quaternions (Hamilton, body -> earth, (w, x, y, z)): q' = c q c^-1 with c = (0, 1, 0, 0), which is
  (w, x, -y, -z).

Telemetry is converted once, where it enters (``tiltlink.link.mavlink.telemetry``); setpoints once, where they leave
(``tiltlink.link.mavlink.outputs``). Nothing else in tiltlink knows about NED or FRD.
"""

from __future__ import annotations

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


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


__all__ = [
    "body_flu_to_frd",
    "body_frd_to_flu",
    "quat_ned_frd_to_nwu_flu",
    "quat_nwu_flu_to_ned_frd",
    "rotate_frd_to_ned",
    "vec_ned_to_nwu",
    "vec_nwu_to_ned",
]
