"""PX4's normalized torque and thrust (v1.14 and later: the control allocator), for a rotor geometry.

PX4 builds the effectiveness matrix E of its rotors (per actuator unit, body FRD: roll, pitch, yaw moment and z
force), takes the pseudo-inverse M and scales M's columns: roll and pitch both by
max(|M_roll| / sqrt(n_roll / 2), |M_pitch| / sqrt(n_pitch / 2)) (n = rotors with a non-zero entry), yaw by the
largest entry of M_yaw, thrust by the mean |entry| of M_thrust (as PX4's allocator source does, and as the
motor outputs in a PX4 SIH log confirm). One normalized unit of a control is then the physical torque [N m] or
thrust [N] that the scaled column produces on the real rotors. For PX4's SIH quad-x: roll and pitch 2.828 N m
(= 2 sqrt(2) 0.2 m 5 N), yaw 0.400 N m (= 4 x 0.1), thrust 20 N (= 4 x 5 N).

Here the rotors are the config's (positions, spins, kappa, u_max; a linear thrust curve, as SIH's). Rotor i at
(x_i, y_i) FLU is at (x_i, -y_i) FRD; thrust T_i = u_max c_i along -z FRD; yaw moment -s_i kappa T_i (FRD), s_i =
+1 for a clockwise rotor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from tiltlink.control.geometry import Geometry
from tiltlink.wire.frames import body_flu_to_frd


class AllocatorUnits(NamedTuple):
    """Physical size of one normalized unit of PX4's allocator input."""

    roll: float  # [N m]
    pitch: float  # [N m]
    yaw: float  # [N m]
    thrust: float  # [N]


class Px4Rotor(NamedTuple):
    """One rotor as PX4's control allocator sees it (CA_ROTORn_*): position [m] body FRD, KM [N m / N]
    (> 0: counter-clockwise seen from above), CT (thrust coefficient [N] per actuator unit); axis straight up."""

    px: float
    py: float
    km: float
    ct: float = 1.0


def rotors_of(geometry: Geometry) -> tuple[Px4Rotor, ...]:
    """The config's rotors as PX4 parameters would describe them (FRD positions, KM = -spin kappa, CT = u_max)."""
    out = []
    for (x, y), s in zip(geometry.positions, geometry.spin, strict=True):
        fx, fy, _ = body_flu_to_frd((x, y, 0.0))
        out.append(Px4Rotor(fx, fy, -s * geometry.kappa, geometry.u_max))
    return tuple(out)


def allocator_units(geometry: Geometry, px4_rotors: Sequence[Px4Rotor] | None = None) -> AllocatorUnits:
    """The physical value of one normalized unit of roll, pitch, yaw torque and thrust, as PX4 scales them.

    PX4 derives its allocation from its own CA_ROTOR* (``px4_rotors``; default: the config's geometry as PX4
    would describe it); the physical torque of a unit is what that allocation makes the config's real rotors
    (positions, u_max, kappa) produce. Rotor i of PX4 is rotor i of the config (the vehicle check holds them
    equal in order, signs and ratios).
    """
    rotors = rotors_of(geometry) if px4_rotors is None else tuple(px4_rotors)
    if len(rotors) != geometry.n_rotors:
        raise ValueError(f"PX4 has {len(rotors)} rotors, the config {geometry.n_rotors}")
    # PX4's effectiveness per actuator unit (FRD, axis a = (0, 0, -1)): moment ct (p x a) - ct km a, force ct a
    e_px4 = np.array([[-r.ct * r.py for r in rotors], [r.ct * r.px for r in rotors],
                      [r.ct * r.km for r in rotors], [-r.ct for r in rotors]])  # fmt: skip
    u_max, kappa = geometry.u_max, geometry.kappa
    # the real rotors' wrench per actuator unit (c_i = 1: T_i = u_max): roll, pitch, yaw [N m], z force [N] FRD
    e = np.array(
        [
            [y * u_max for (x, y), s in zip(geometry.positions, geometry.spin, strict=True)],
            [x * u_max for (x, y), s in zip(geometry.positions, geometry.spin, strict=True)],
            [-s * kappa * u_max for s in geometry.spin],
            [-u_max for _ in geometry.spin],
        ]
    )
    m = np.linalg.pinv(e_px4)  # n x 4
    nz = np.abs(m) > 1e-3 * np.abs(m).max()

    def norm(col: int) -> float:
        n = int(nz[:, col].sum())
        return float(np.linalg.norm(m[:, col])) / math.sqrt(n / 2.0) if n else 0.0

    s_rp = max(norm(0), norm(1))
    s_yaw = float(np.abs(m[:, 2]).max())
    s_thr = float(np.abs(m[nz[:, 3], 3]).mean())
    scaled = m / np.array([s_rp, s_rp, s_yaw, s_thr])
    wrench = e @ scaled  # column k: the wrench of one normalized unit of control k on the real rotors
    return AllocatorUnits(float(wrench[0, 0]), float(wrench[1, 1]), float(wrench[2, 2]), float(wrench[3, 3]))


__all__ = ["AllocatorUnits", "Px4Rotor", "allocator_units", "rotors_of"]
