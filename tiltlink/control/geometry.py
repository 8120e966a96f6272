"""Rotor geometry as data, and the mixer B of eq. (8) that follows from it.

Frames: body x forward, y left, z up. A rotor at ``(x_i, y_i)`` producing thrust ``u_i`` [N] along +z gives
``τ_x = y_i u_i``, ``τ_y = -x_i u_i`` and a yaw reaction ``τ_z = s_i κ u_i`` with ``s_i = +1`` for a rotor
spinning clockwise seen from above and ``-1`` counter-clockwise. For the paper's plus layout this is exactly
eq. (9).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tiltlink.wire.vehicle_config import plus_layout

Mat4 = tuple[tuple[float, float, float, float], ...]


@dataclass(frozen=True)
class Geometry:
    """Rotor positions [m], spin directions, thrust limits [N], κ [N m/N], rotor lag [s], thrust curve factor."""

    layout: str
    positions: tuple[tuple[float, float], ...]
    spin: tuple[int, ...]
    arm_length: float
    u_min: float
    u_max: float
    kappa: float
    time_constant: float = 0.0
    thrust_model_factor: float = 0.0
    B: Mat4 = field(init=False, repr=False, compare=False)  # mixer, eq. (8): v = B u
    B_inv: Mat4 = field(init=False, repr=False, compare=False)  # eq. (40): u = B⁻¹ v

    def __post_init__(self) -> None:
        if len(self.positions) != 4 or len(self.spin) != 4:
            raise ValueError("tiltlink allocates four rotors: give four positions and four spins")
        if any(s not in (1, -1) for s in self.spin):
            raise ValueError(f"spin must be +1 (cw) or -1 (ccw), got {self.spin!r}")
        if not (0.0 <= self.u_min < self.u_max):
            raise ValueError(f"need 0 <= u_min < u_max, got u_min={self.u_min}, u_max={self.u_max}")
        b = (
            tuple(1.0 for _ in self.positions),
            tuple(y for _, y in self.positions),
            tuple(-x for x, _ in self.positions),
            tuple(s * self.kappa for s in self.spin),
        )
        m = np.array(b, dtype=float)
        if abs(np.linalg.det(m)) < 1e-12 * max(1.0, float(np.abs(m).max())) ** 4:
            raise ValueError("the rotor layout gives a singular mixer B: thrust and torques are not independent")
        inv = np.linalg.inv(m)
        object.__setattr__(self, "B", b)
        object.__setattr__(self, "B_inv", tuple(tuple(float(x) for x in row) for row in inv))

    @property
    def n_rotors(self) -> int:
        return len(self.positions)

    def mix(self, u: tuple[float, ...]) -> tuple[float, float, float, float]:
        """Eq. (8): ``(f, τx, τy, τz) = B u``."""
        return tuple(sum(b * x for b, x in zip(row, u, strict=True)) for row in self.B)  # type: ignore[return-value]

    def unmix(self, v: tuple[float, float, float, float]) -> tuple[float, ...]:
        """Eq. (40): ``u = B⁻¹ v``."""
        f, tx, ty, tz = v
        return tuple(r[0] * f + r[1] * tx + r[2] * ty + r[3] * tz for r in self.B_inv)

    def is_paper_plus(self) -> bool:
        """True when B is exactly eq. (9) (the printed allocation (41)-(47) applies verbatim)."""
        pos, spin = plus_layout(self.arm_length)
        return self.positions == pos and self.spin == spin
