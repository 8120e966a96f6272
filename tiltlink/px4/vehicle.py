"""The vehicle as PX4 describes it in its parameters, against the config: pure comparisons and unit conversions.

No sockets here: the parameters arrive as a ``{name: value}`` mapping (a link's parameter service reads
them). What is read: CA_ROTOR_COUNT, CA_ROTORn_PX/PY/KM/CT (the allocator's geometry, body FRD),
MC_{ROLL,PITCH,YAW}RATE_P/I/D/K/FF (the rate loop, normalized torque per rad/s), MC_YAW_TQ_CUTOFF [Hz],
MPC_THR_HOVER, THR_MDL_FAC, COM_OF_LOSS_T [s].

PX4's rate loop is torque_norm = K (P e + I + D d(-omega)/dt) + FF omega_sp per axis; one normalized unit of
torque is ``AllocatorUnits`` [N m] (``tiltlink.px4.units``), so PX4's proportional gain is K P unit
[N m / (rad/s)] against the law's K_d [N m s] (eq. (21) through ``rates`` mode: tau = K_d (omega_sp - omega)).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from tiltlink.control.geometry import Geometry
from tiltlink.control.laws import AttitudeGains as Gains
from tiltlink.px4.units import AllocatorUnits, Px4Rotor
from tiltlink.wire.frames import body_flu_to_frd

AXES = ("ROLL", "PITCH", "YAW")
RATE_TERMS = ("P", "I", "D", "K", "FF")
#: read at connect time, in this order (rotor parameters follow CA_ROTOR_COUNT)
LOOP_PARAMS = (
    *(f"MC_{a}RATE_{t}" for a in AXES for t in RATE_TERMS),
    "MC_YAW_TQ_CUTOFF",
    "MPC_THR_HOVER",
    "THR_MDL_FAC",
    "COM_OF_LOSS_T",
)
#: a rotor's position coordinate counts as equal when the normalized values differ by less than this
POSITION_TOL = 0.05


def rotor_params(n: int) -> tuple[str, ...]:
    """CA_ROTORi_PX/PY/KM/CT for i < n."""
    return tuple(f"CA_ROTOR{i}_{k}" for i in range(n) for k in ("PX", "PY", "KM", "CT"))


@dataclass(frozen=True)
class Px4Vehicle:
    """What PX4 said about the vehicle (``values``: every parameter read, by name)."""

    rotors: tuple[Px4Rotor, ...]
    values: Mapping[str, float | int]

    @classmethod
    def from_params(cls, values: Mapping[str, float | int]) -> Px4Vehicle:
        n = int(values["CA_ROTOR_COUNT"])
        rotors = tuple(
            Px4Rotor(*(float(values[f"CA_ROTOR{i}_{k}"]) for k in ("PX", "PY", "KM", "CT"))) for i in range(n)
        )
        return cls(rotors, dict(values))

    def rate_gain(self, axis: int, units: AllocatorUnits) -> float:
        """PX4's proportional rate gain on ``axis`` (0 roll, 1 pitch, 2 yaw) [N m / (rad/s)]: K P unit."""
        a = AXES[axis]
        unit = (units.roll, units.pitch, units.yaw)[axis]
        return float(self.values[f"MC_{a}RATE_K"]) * float(self.values[f"MC_{a}RATE_P"]) * unit


def _spin_name(s: float) -> str:
    return "cw" if s > 0 else "ccw"


def layout_mismatch(vehicle: Px4Vehicle, geometry: Geometry) -> str | None:
    """None when PX4's CA_ROTOR* describe the config's rotors (count, order, positions' signs and ratios, spin
    directions), else one line naming the first rotor that differs and both values."""
    n = geometry.n_rotors
    if len(vehicle.rotors) != n:
        return f"PX4 has CA_ROTOR_COUNT {len(vehicle.rotors)}, the config {n} rotors"
    frd = [body_flu_to_frd((x, y, 0.0))[:2] for x, y in geometry.positions]
    scale_c = max(abs(c) for p in frd for c in p)
    scale_p = max(max(abs(r.px), abs(r.py)) for r in vehicle.rotors)
    if scale_p <= 0.0:
        return "PX4's CA_ROTOR*_PX/PY are all zero"
    for i, ((cx, cy), r, s) in enumerate(zip(frd, vehicle.rotors, geometry.spin, strict=True)):
        same_pos = (abs(cx / scale_c - r.px / scale_p) < POSITION_TOL
                    and abs(cy / scale_c - r.py / scale_p) < POSITION_TOL)  # fmt: skip
        px4_spin = -1 if r.km > 0 else 1  # KM > 0: counter-clockwise seen from above (config spin -1)
        if not same_pos or r.km == 0.0 or px4_spin != s:
            return (
                f"rotor {i} disagrees: config FRD ({cx:+.3f}, {cy:+.3f}) m {_spin_name(s)}, PX4 CA_ROTOR{i} "
                f"PX {r.px:+g} PY {r.py:+g} KM {r.km:+g} ({_spin_name(px4_spin)}); a wrong motor order or spin "
                "direction crashes: fix the config's [rotors] or PX4's CA_ROTOR*"
            )
    return None


def rate_loop_fractions(vehicle: Px4Vehicle, gains: Gains, units: AllocatorUnits) -> tuple[float, float, float]:
    """PX4's proportional rate gain over the law's K_d per axis (1.0 = equal)."""
    kd = (gains.kd_xy, gains.kd_xy, gains.kd_z)
    return tuple(vehicle.rate_gain(i, units) / kd[i] for i in range(3))  # type: ignore[return-value]


def rate_loop_report(vehicle: Px4Vehicle, gains: Gains, units: AllocatorUnits) -> str:
    """One line: how far PX4's rate loop is from the law's K_d, and what else it adds."""
    fr = rate_loop_fractions(vehicle, gains, units)
    v = vehicle.values
    extra = []
    for a in AXES:
        terms = [f"{t} {float(v[f'MC_{a}RATE_{t}']):g}" for t in ("I", "D", "FF") if float(v[f"MC_{a}RATE_{t}"])]
        if terms:
            extra.append(f"{a.lower()} {', '.join(terms)}")
    cutoff = float(v.get("MC_YAW_TQ_CUTOFF", 0.0))
    if cutoff > 0.0:
        extra.append(f"yaw torque low-pass {cutoff:g} Hz")
    tail = f"; on top: {'; '.join(extra)}" if extra else ""
    return (
        f"PX4's rate loop against the law's K_d (MC_*RATE_K x P x unit torque): roll {100 * fr[0]:.0f} %, "
        f"pitch {100 * fr[1]:.0f} %, yaw {100 * fr[2]:.0f} %{tail} (--px4-rate-gains match sets it to K_d)"
    )


def matched_rate_params(gains: Gains, units: AllocatorUnits) -> dict[str, float]:
    """The rate-loop parameters that make PX4's rate loop the law's K_d: P = K_d / unit (normalized torque per
    rad/s), K 1, I, D, FF 0, and the yaw torque low-pass off."""
    kd = (gains.kd_xy, gains.kd_xy, gains.kd_z)
    unit = (units.roll, units.pitch, units.yaw)
    out: dict[str, float] = {}
    for i, a in enumerate(AXES):
        p = kd[i] / unit[i]
        if not (math.isfinite(p) and p > 0.0):
            raise ValueError(f"cannot match {a.lower()}: K_d {kd[i]:g} N m s over unit torque {unit[i]:g} N m")
        out.update({f"MC_{a}RATE_P": p, f"MC_{a}RATE_I": 0.0, f"MC_{a}RATE_D": 0.0,
                    f"MC_{a}RATE_FF": 0.0, f"MC_{a}RATE_K": 1.0})  # fmt: skip
    out["MC_YAW_TQ_CUTOFF"] = 0.0
    return out


def units_line(units: AllocatorUnits) -> str:
    """The normalization, said once at start."""
    return (
        f"PX4's normalization from its CA_ROTOR* and the config's rotors: 1 normalized roll torque = "
        f"{units.roll:.2f} N m, pitch {units.pitch:.2f} N m, yaw {units.yaw:.2f} N m, thrust {units.thrust:.1f} N"
    )


__all__ = [
    "AXES",
    "LOOP_PARAMS",
    "Px4Vehicle",
    "layout_mismatch",
    "matched_rate_params",
    "rate_loop_fractions",
    "rate_loop_report",
    "rotor_params",
    "units_line",
]
