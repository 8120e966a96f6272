"""PX4-style multirotor mixing: v1.13 normalized group-0 controls -> relative rotor thrusts, with PX4's
sequential desaturation (MC_AIRMODE 0/1/2). Pure numpy; frames are PX4's body FRD.

Normalization (PX4 v1.13 ``px_generate_mixers.py``, general geometry)
-------------------------------------------------------------------
Per rotor i at (x_i, y_i) [m] in the paper's body frame (x forward, y left), spin s_i (+1 CW seen from above),
yaw moment kappa [N m/N] per newton, the FRD effectiveness of one newton of rotor thrust is the column

    A[:, i] = (y_i, x_i, -s_i kappa, 1)       rows: roll torque tau_x, pitch torque tau_y, yaw torque tau_z
                                                   [N m] (FRD), collective thrust f [N] (along -z body)

(y_i, the paper's "left" coordinate, equals -y_FRD; a CW rotor's reaction torque is -kappa about FRD z.)
M = pinv(A) (n x 4) is normalized column by column, P = M / s with

    s_rp = max(||M[:,0]||, ||M[:,1]||) / sqrt(n / 2)    (roll and pitch share one divisor)
    s_y  = max_i |M[i,2]|                               (yaw divided by its largest entry)
    s_t  = mean of the nonzero entries of M[:,3]        (thrust divided by its mean)

and the relative thrust of rotor i (T_i / T_max, T_max = u_max) for controls c = (roll, pitch, yaw, throttle)
is u_i = sum_j P[i, j] c_j before desaturation. Because A M = I (full row rank), A (T_max P c) = T_max c / s,
so the controls that produce a physical FRD wrench (tau_x, tau_y, tau_z, f) exactly (all u_i in [0, 1]) are

    roll = s_rp tau_x / T_max,  pitch = s_rp tau_y / T_max,  yaw = s_y tau_z / T_max,  throttle = s_t f / T_max.

PX4 v1.14+ (the control allocator, ControlAllocationPseudoInverse, ``normalization="allocator"``) counts only
the rotors with a non-zero entry (|M[i, j]| > 1e-3) and takes the yaw column's largest entry:

    s_rp = max over j in (roll, pitch) of sqrt(||M[:,j]||^2 / (n_j / 2)),  s_y = max_i M[i,2],
    s_t  = mean of |M[i,3]| over the non-zero entries.

For the X quad both give the same numbers (SIH quad-x: 1 unit of roll or pitch = 2.828 N m, yaw 0.400 N m,
thrust 20 N; docs/px4.md#normalized-torque-and-thrust); for the plus quad the allocator's roll/pitch unit is sqrt(2)
times smaller (two rotors per axis instead of four).

For the plus and X quads s_rp = 1 / (2 L), s_y = 1 / (4 kappa), s_t = 1 / 4 (L = centre-to-rotor distance):
roll = tau_x / (2 L T_max), pitch = tau_y / (2 L T_max), yaw = tau_z / (4 kappa T_max), throttle = f / (4 T_max),
and P is PX4's quad_x table {-.7071, +.7071, +1, 1}, ... (quad_plus {-1, 0, +1, 1}, ...) in output order.

Output (sitl.autopilot): rotor i gets T_i = u_i T_max [N]. The THR_MDL_FAC curve is inverted before the motor
command and applied again by the rotor model, so it cancels; an armed rotor never stops, so T_i below the
vehicle's u_min is raised to u_min (a running rotor's minimum), and a disarmed vehicle's rotors are stopped.

Desaturation (PX4 MultirotorMixer / ControlAllocationSequentialDesaturation)
--------------------------------------------------------------------------
MC_AIRMODE 0: mix roll+pitch+thrust; reduce thrust only; then shift along roll, then pitch; add yaw and
desaturate along yaw with 15 % temporary headroom above 1; finally reduce thrust only. 1: as 0 but thrust may
also rise (roll/pitch never reduced). 2: mix all four, desaturate along thrust, then along yaw. Each
desaturation applies the gain k = k_min + k_max from the outputs beyond the limits, then half the gain found
again. Outputs are then clipped to [0, 1].
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["Px4Mixer", "desaturate", "desaturation_gain"]


def desaturation_gain(direction: Sequence[float], u: Sequence[float], lo: float, hi: float) -> float:
    """PX4's compute_desaturation_gain: k such that u + k direction is least saturated [-]."""
    k_min = 0.0
    k_max = 0.0
    for d, x in zip(direction, u, strict=True):
        if -1e-7 < d < 1e-7:
            continue
        if x < lo:
            k = (lo - x) / d
            k_min, k_max = min(k_min, k), max(k_max, k)
        if x > hi:
            k = (hi - x) / d
            k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


def desaturate(
    u: Sequence[float], direction: Sequence[float], lo: float = 0.0, hi: float = 1.0, reduce_only: bool = False
) -> list[float]:
    """PX4's minimize_saturation: shift u along direction by the gain, then by half the remaining gain.

    ``reduce_only`` (for the thrust direction) refuses a first gain > 0, i.e. never raises thrust.
    """
    k1 = desaturation_gain(direction, u, lo, hi)
    if reduce_only and k1 > 0.0:
        return list(u)
    v = [x + k1 * d for x, d in zip(u, direction, strict=True)]
    k2 = 0.5 * desaturation_gain(direction, v, lo, hi)
    return [x + k2 * d for x, d in zip(v, direction, strict=True)]


class Px4Mixer:
    """Normalized mixing for one rotor geometry (see the module docstring for the exact formulas)."""

    def __init__(
        self,
        positions: tuple[tuple[float, float], ...] | list[tuple[float, float]],
        spin: tuple[int, ...] | list[int],
        kappa: float,
        u_max: float,
        normalization: str = "mixer",
    ) -> None:
        """positions [m] (x forward, y left), spin +1 CW / -1 CCW, kappa [N m/N], u_max = T_max [N];
        ``normalization`` "mixer" (PX4 v1.13's mixer files) or "allocator" (v1.14+'s control allocator)."""
        n = len(positions)
        if n < 4 or len(spin) != n:
            raise ValueError("need at least 4 rotors with one spin each")
        if normalization not in ("mixer", "allocator"):
            raise ValueError(f"normalization must be 'mixer' or 'allocator', got {normalization!r}")
        a = np.empty((4, n))
        for i, ((x, y), s) in enumerate(zip(positions, spin, strict=True)):
            a[:, i] = (float(y), float(x), -float(s) * float(kappa), 1.0)
        m = np.linalg.pinv(a)
        scales = _allocator_scales(m) if normalization == "allocator" else _mixer_scales(m)
        scales[np.abs(scales) < 1e-9] = 1.0
        self.n = n
        self.u_max = float(u_max)
        self.effectiveness = a
        """A (4 x n): FRD (tau_x, tau_y, tau_z, f) per newton of each rotor [m, m, N m/N, -]."""
        self.scales = scales
        """(s_rp, s_rp, s_y, s_t) [1/m, 1/m, 1/(N m/N), -]: control_j = scales_j wrench_j / T_max."""
        self.matrix = m / scales
        """P (n x 4): relative rotor thrust per unit (roll, pitch, yaw, throttle) control [-]."""
        self._cols = tuple(tuple(float(x) for x in self.matrix[:, j]) for j in range(4))

    # -- physical <-> normalized ----------------------------------------------------------------------------
    def controls_from_wrench(self, wrench_frd: np.ndarray) -> np.ndarray:
        """(tau_x, tau_y, tau_z [N m], f [N]) FRD -> (roll, pitch, yaw, throttle) [-]."""
        return self.scales * np.asarray(wrench_frd, dtype=float) / self.u_max

    def wrench_from_controls(self, controls: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`controls_from_wrench` [N m, N m, N m, N]."""
        return np.asarray(controls, dtype=float) * self.u_max / self.scales

    def torque_authority(self) -> np.ndarray:
        """Physical torque per unit normalized roll/pitch/yaw control (T_max / s) [N m]."""
        return self.u_max / self.scales[:3]

    # -- mixing ---------------------------------------------------------------------------------------------
    def mix(self, controls: np.ndarray, airmode: int = 0) -> np.ndarray:
        """(roll, pitch, yaw in -1..1, throttle in 0..1) -> relative rotor thrusts in [0, 1], output order.

        Non-finite controls count as 0. ``airmode`` is MC_AIRMODE (0 disabled, 1 roll/pitch, 2 roll/pitch/yaw).
        """
        c = [float(x) if math.isfinite(float(x)) else 0.0 for x in controls[:4]]
        r, p, y = (min(max(x, -1.0), 1.0) for x in c[:3])
        t = min(max(c[3], 0.0), 1.0)
        roll, pitch, yaw, thrust = self._cols
        if airmode == 2:
            u = [a * r + b * p + e * y + d * t for a, b, e, d in zip(roll, pitch, yaw, thrust, strict=True)]
            u = desaturate(u, thrust)
            u = desaturate(u, yaw)
        elif airmode == 1:
            u = [a * r + b * p + d * t for a, b, d in zip(roll, pitch, thrust, strict=True)]
            u = desaturate(u, thrust)
            u = self._mix_yaw(u, y)
        else:
            u = [a * r + b * p + d * t for a, b, d in zip(roll, pitch, thrust, strict=True)]
            u = desaturate(u, thrust, reduce_only=True)
            u = desaturate(u, roll)
            u = desaturate(u, pitch)
            u = self._mix_yaw(u, y)
        return np.clip(np.array(u), 0.0, 1.0)

    def _mix_yaw(self, u: list[float], yaw: float) -> list[float]:
        yc, tc = self._cols[2], self._cols[3]
        u = [x + yaw * d for x, d in zip(u, yc, strict=True)]
        u = desaturate(u, yc, 0.0, 1.15)
        return desaturate(u, tc, reduce_only=True)


def _mixer_scales(m: np.ndarray) -> np.ndarray:
    """PX4 v1.13 px_generate_mixers: (s_rp, s_rp, s_y, s_t) of the pseudo-inverse ``m`` (n x 4)."""
    n = m.shape[0]
    col = np.linalg.norm(m, axis=0)
    s_rp = max(col[0], col[1]) / math.sqrt(n / 2.0)
    s_y = float(np.max(np.abs(m[:, 2])))
    nz = m[:, 3][np.abs(m[:, 3]) > 1e-9]
    s_t = float(np.mean(nz))
    return np.array([s_rp, s_rp, s_y, s_t])


def _allocator_scales(m: np.ndarray) -> np.ndarray:
    """PX4 v1.14+ control allocator (normalizeControlAllocationMatrix): (s_rp, s_rp, s_y, s_t) of ``m``."""
    rp = []
    for j in (0, 1):
        k = int(np.count_nonzero(np.abs(m[:, j]) > 1e-3))
        rp.append(math.sqrt(float(np.sum(m[:, j] ** 2)) / (k / 2.0)) if k else 1.0)
    s_rp = max(rp)
    s_y = float(np.max(m[:, 2]))
    t = np.abs(m[:, 3])
    nz = t[t > np.finfo(np.float32).eps]
    s_t = float(np.mean(nz)) if nz.size else 1.0
    return np.array([s_rp, s_rp, s_y, s_t])


def command_from_relative_thrust(rel: float, thrust_model_factor: float) -> float:
    """Invert PX4's THR_MDL_FAC curve rel = f c^2 + (1 - f) c for the motor command c in [0, 1] [-]."""
    f = thrust_model_factor
    rel = min(max(rel, 0.0), 1.0)
    if f <= 1e-6:
        return rel
    b = (1.0 - f) / (2.0 * f)
    return -b + math.sqrt(b * b + rel / f)
