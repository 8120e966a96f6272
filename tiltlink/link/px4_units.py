"""PX4's normalized torque and thrust (v1.14 and later: the control allocator), for a rotor geometry.

PX4 builds the effectiveness matrix E of its rotors (per actuator unit, body FRD: roll, pitch, yaw moment and z
force), takes the pseudo-inverse M and scales M's columns: roll and pitch both by
max(|M_roll| / sqrt(n_roll / 2), |M_pitch| / sqrt(n_pitch / 2)) (n = rotors with a non-zero entry), yaw by the
largest entry of M_yaw, thrust by the mean |entry| of M_thrust (../shared/notes/px4-observed.md). One normalized
unit of a control is then the physical torque [N m] or thrust [N] that the scaled column produces on the real
rotors. For PX4's SIH quad-x: roll and pitch 2.828 N m, yaw 0.400 N m, thrust 20 N.

Here the rotors are the config's (positions, spins, kappa, u_max; a linear thrust curve, as SIH's). Rotor i at
(x_i, y_i) FLU is at (x_i, -y_i) FRD; thrust T_i = u_max c_i along -z FRD; yaw moment -s_i kappa T_i (FRD), s_i =
+1 for a clockwise rotor.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tiltlink.control.geometry import Geometry
from tiltlink.link.frames import Vec3, body_flu_to_frd
from tiltlink.link.setpoints import clamp


class AllocatorUnits(NamedTuple):
    """Physical size of one normalized unit of PX4's allocator input."""

    roll: float  # [N m]
    pitch: float  # [N m]
    yaw: float  # [N m]
    thrust: float  # [N]


def allocator_units(geometry: Geometry) -> AllocatorUnits:
    """The physical value of one normalized unit of roll, pitch, yaw torque and thrust, as PX4 scales them."""
    u_max, kappa = geometry.u_max, geometry.kappa
    # rows: roll, pitch, yaw moment [N m], z force [N], per actuator unit (c_i = 1: T_i = u_max)
    e = np.array(
        [
            [y * u_max for (x, y), s in zip(geometry.positions, geometry.spin, strict=True)],
            [x * u_max for (x, y), s in zip(geometry.positions, geometry.spin, strict=True)],
            [-s * kappa * u_max for s in geometry.spin],
            [-u_max for _ in geometry.spin],
        ]
    )
    m = np.linalg.pinv(e)  # n x 4
    nz = np.abs(m) > 1e-3 * np.abs(m).max()

    def norm(col: int) -> float:
        n = int(nz[:, col].sum())
        return float(np.linalg.norm(m[:, col])) / math.sqrt(n / 2.0) if n else 0.0

    s_rp = max(norm(0), norm(1))
    s_yaw = float(np.abs(m[:, 2]).max())
    s_thr = float(np.abs(m[nz[:, 3], 3]).mean())
    scaled = m / np.array([s_rp, s_rp, s_yaw, s_thr])
    wrench = e @ scaled  # column k: the wrench of one normalized unit of control k
    return AllocatorUnits(
        float(wrench[0, 0]), float(wrench[1, 1]), float(wrench[2, 2]), float(wrench[3, 3])
    )


def torque_thrust_setpoint(f: float, tau_flu: Vec3, units: AllocatorUnits) -> tuple[float, float, float, float]:
    """(roll, pitch, yaw in [-1, 1], thrust in [0, 1]) normalized for PX4's allocator, from collective thrust f [N]
    and body torque FLU [N m]. The thrust set point's z is minus the returned thrust (z down in FRD)."""
    tx, ty, tz = body_flu_to_frd(tau_flu)
    return (
        clamp(tx / units.roll, -1.0, 1.0),
        clamp(ty / units.pitch, -1.0, 1.0),
        clamp(tz / units.yaw, -1.0, 1.0),
        clamp(f / units.thrust, 0.0, 1.0),
    )


__all__ = ["AllocatorUnits", "allocator_units", "torque_thrust_setpoint"]
