"""Control allocation, Sec. V: from a desired virtual input v = (f, τ) to rotor thrusts u within limits.

Every allocator has the same signature, ``allocate(f, τx, τy, τz) -> Allocation``, so they swap by a flag:

* :class:`PlusPrioritized` — eqs. (41)-(47) exactly as printed, for the paper's plus layout (9);
* :class:`Prioritized` — the same priority order (roll/pitch torque first, shrunk along its own direction when it
  must shrink; then collective thrust; then yaw torque) computed exactly for any invertible four-rotor layout:
  the (τx, τy) projection of the attainable set (39) is a zonotope (a polygon with edges parallel to the rotors'
  torque columns), and for fixed (τx, τy) the (f, τz) feasible set is a polygon whose projections Fourier–Motzkin
  elimination gives in closed form;
* :class:`Clip` — the naive baseline: ``u = clip(B⁻¹ v)``;
* :class:`SequentialDesaturation` — PX4's control_allocator strategy (MC_AIRMODE 0/1/2), written fresh from
  its description in ``docs/px4.md#px4-baselines``.

``Allocation`` holds the applied virtual input v̂ = B u, the rotor thrusts, and which stage constrained what.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

from tiltlink.control.geometry import Geometry

ALLOCATORS = ("prioritized", "clip", "px4")


class Allocation(NamedTuple):
    f: float  # [N] applied collective thrust f̂
    tau: tuple[float, float, float]  # [N m] applied torque τ̂
    u: tuple[float, ...]  # [N] rotor thrusts, each within [u_min, u_max]
    tilt_limited: bool  # roll/pitch torque was changed (stage 1)
    thrust_limited: bool  # collective thrust was changed (stage 2)
    yaw_limited: bool  # yaw torque was changed (stage 3)


class Allocator(Protocol):
    def __call__(self, f: float, tx: float, ty: float, tz: float) -> Allocation: ...


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _changed(a: float, b: float) -> bool:
    """A stage flag: the applied value differs from the demand by more than rounding."""
    return abs(a - b) > 1e-9 * (1.0 + abs(b))


class PlusPrioritized:
    """Eqs. (41)-(47) for the plus layout of eq. (9), verbatim; u from (40) in closed form."""

    __slots__ = ("inv2l", "inv4k", "kappa", "l", "tmax", "u_max", "u_min")

    def __init__(self, geometry: Geometry) -> None:
        if not geometry.is_paper_plus():
            raise ValueError("PlusPrioritized needs the paper's plus layout (eq. 9); use Prioritized")
        self.l = geometry.arm_length
        self.kappa = geometry.kappa
        self.u_min = geometry.u_min
        self.u_max = geometry.u_max
        self.tmax = (geometry.u_max - geometry.u_min) * geometry.arm_length  # τ_max,xy of (42)-(43)
        self.inv2l = 1.0 / (2.0 * geometry.arm_length)
        self.inv4k = 1.0 / (4.0 * geometry.kappa)

    def __call__(self, f: float, tx: float, ty: float, tz: float) -> Allocation:
        l, k, tmax = self.l, self.kappa, self.tmax
        # (41)-(43): roll and pitch torque first
        htx = -tmax if tx < -tmax else tmax if tx > tmax else tx
        hty = -tmax if ty < -tmax else tmax if ty > tmax else ty
        ax = abs(htx) / l
        ay = abs(hty) / l
        # (44)-(45): then the collective thrust
        f_min = 4.0 * self.u_min + ax + ay
        f_max = 4.0 * self.u_max - ax - ay
        hf = f_min if f < f_min else f_max if f > f_max else f
        # (46)-(47): the yaw torque last
        z_min = k * max(4.0 * self.u_min - hf + 2.0 * ay, -4.0 * self.u_max + hf + 2.0 * ax)
        z_max = k * min(4.0 * self.u_max - hf - 2.0 * ay, -4.0 * self.u_min + hf - 2.0 * ax)
        htz = z_min if tz < z_min else z_max if tz > z_max else tz
        # (40) for B of (9)
        a = 0.25 * hf
        bx = htx * self.inv2l
        by = hty * self.inv2l
        bz = htz * self.inv4k
        lo, hi = self.u_min, self.u_max
        u = (
            _clamp(a - by + bz, lo, hi),  # rounding only: v̂ is attainable by construction
            _clamp(a + bx - bz, lo, hi),
            _clamp(a + by + bz, lo, hi),
            _clamp(a - bx - bz, lo, hi),
        )
        return Allocation(
            hf, (htx, hty, htz), u, _changed(htx, tx) or _changed(hty, ty), _changed(hf, f), _changed(htz, tz)
        )


class Prioritized:
    """The paper's priority order, exact for any four-rotor layout with an invertible mixer.

    Stage 1 keeps the direction of (τx, τy) and shrinks it onto the boundary of the attainable (τx, τy) polygon
    (a zonotope: centre c, half-edges h_i = B_xy,i (u_max - u_min)/2). Stage 2 clips f to the interval over which
    some τz keeps every rotor in range (Fourier–Motzkin over τz, pairs of rotor rows). Stage 3 clips τz to the
    interval left at f̂. For the plus layout stages 2 and 3 give exactly (44)-(47).
    """

    __slots__ = ("B", "edges", "fz_rows", "pairs", "rows", "u_max", "u_min")

    def __init__(self, geometry: Geometry) -> None:
        self.B = geometry.B
        self.u_min = lo = geometry.u_min
        self.u_max = hi = geometry.u_max
        self.rows = geometry.B_inv
        half = 0.5 * (hi - lo)
        mid = 0.5 * (hi + lo)
        gens = [(geometry.B[1][i] * half, geometry.B[2][i] * half) for i in range(4)]
        cx = sum(geometry.B[1][i] for i in range(4)) * mid
        cy = sum(geometry.B[2][i] for i in range(4)) * mid
        edges: list[tuple[float, float, float, float]] = []
        for gx, gy in gens:
            n = math.hypot(gx, gy)
            if n == 0.0:
                continue
            nx, ny = -gy / n, gx / n
            if any(abs(nx * ex + ny * ey) > 1.0 - 1e-12 for ex, ey, _, _ in edges):
                continue  # parallel to an edge already listed
            bound = sum(abs(nx * hx + ny * hy) for hx, hy in gens)
            nc = nx * cx + ny * cy
            if not (-bound + 1e-12 < nc < bound - 1e-12):
                raise ValueError("zero roll/pitch torque is not attainable with this rotor layout")
            edges.append((nx, ny, bound + nc, -bound + nc))  # -b + n·c <= n·τ <= b + n·c
        self.edges = tuple(edges)
        # For fixed (τx, τy): rotor i gives lo <= base_i + A_if f + A_iz τz <= hi.
        slopes: list[tuple[int, float]] = []  # (i, m_i = -A_if / A_iz): rotor i's τz bounds move as m_i f
        fz: list[int] = []
        for i, r in enumerate(self.rows):
            if abs(r[3]) < 1e-12:
                fz.append(i)
            else:
                slopes.append((i, -r[0] / r[3]))
        self.fz_rows = tuple(fz)
        pairs = []
        for i, mi in slopes:
            for j, mj in slopes:
                if abs(mi - mj) > 1e-12:
                    pairs.append((i, j, 1.0 / (mi - mj)))
        self.pairs = tuple(pairs)

    def _tz_bounds(self, base: list[float], f: float) -> tuple[float, float]:
        zlo, zhi = -math.inf, math.inf
        for i, r in enumerate(self.rows):
            az = r[3]
            if abs(az) < 1e-12:
                continue
            rest = base[i] + r[0] * f
            a = (self.u_min - rest) / az
            b = (self.u_max - rest) / az
            if az < 0.0:
                a, b = b, a
            zlo = a if a > zlo else zlo
            zhi = b if b < zhi else zhi
        return zlo, zhi

    def __call__(self, f: float, tx: float, ty: float, tz: float) -> Allocation:
        lo, hi = self.u_min, self.u_max
        # v attainable as it is (every cycle of an unsaturated flight): u = B⁻¹ v, and no stage changes v. The
        # same sums in the same order as the staged path's: its result to the last bit inside the attainable set
        # (on the boundary the stages may clip v by an ulp, which this keeps).
        u = tuple([r[1] * tx + r[2] * ty + r[0] * f + r[3] * tz for r in self.rows])
        if lo <= min(u) and max(u) <= hi:
            return Allocation(f, (tx, ty, tz), u, False, False, False)
        return self.staged(f, tx, ty, tz)

    def staged(self, f: float, tx: float, ty: float, tz: float) -> Allocation:
        """The three stages (class doc), whether or not v is attainable as it is."""
        rows = self.rows
        lo, hi = self.u_min, self.u_max
        # Stage 1: (τx, τy), shrunk along its own direction onto the attainable polygon.
        alpha = 1.0
        for nx, ny, upper, lower in self.edges:
            d = nx * tx + ny * ty
            if d > 0.0 and alpha * d > upper:
                alpha = upper / d
            elif d < 0.0 and alpha * d < lower:
                alpha = lower / d
        htx, hty = alpha * tx, alpha * ty
        base = [r[1] * htx + r[2] * hty for r in rows]
        # Stage 2: f over which some τz keeps all rotors in range (Fourier–Motzkin over τz).
        f_lo, f_hi = -math.inf, math.inf
        for i in self.fz_rows:  # rotors that no yaw torque moves
            a, b = (lo - base[i]) / rows[i][0], (hi - base[i]) / rows[i][0]
            if a > b:
                a, b = b, a
            f_lo, f_hi = max(f_lo, a), min(f_hi, b)
        for i, j, inv_dm in self.pairs:
            # lower_i(f) <= upper_j(f), where lower/upper are rotor i's/j's τz bounds, linear in f
            ri, rj = rows[i], rows[j]
            di = ((lo if ri[3] > 0 else hi) - base[i]) / ri[3]
            cj = ((hi if rj[3] > 0 else lo) - base[j]) / rj[3]
            bound = (cj - di) * inv_dm  # (m_i - m_j) f <= c_j - d_i
            if inv_dm > 0.0:
                if bound < f_hi:
                    f_hi = bound
            elif bound > f_lo:
                f_lo = bound
        if f_lo > f_hi:  # rounding at a vertex
            f_lo = f_hi = 0.5 * (f_lo + f_hi)
        hf = f_lo if f < f_lo else f_hi if f > f_hi else f
        # Stage 3: τz within what is left at f̂.
        z_lo, z_hi = self._tz_bounds(base, hf)
        if z_lo > z_hi:
            z_lo = z_hi = 0.5 * (z_lo + z_hi)
        htz = z_lo if tz < z_lo else z_hi if tz > z_hi else tz
        u = tuple(_clamp(base[i] + r[0] * hf + r[3] * htz, lo, hi) for i, r in enumerate(rows))
        return Allocation(hf, (htx, hty, htz), u, alpha < 1.0 - 1e-9, _changed(hf, f), _changed(htz, tz))


class Clip:
    """Naive per-rotor clipping: ``u = clip(B⁻¹ v, u_min, u_max)``; v̂ = B u."""

    __slots__ = ("geometry",)

    def __init__(self, geometry: Geometry) -> None:
        self.geometry = geometry

    def __call__(self, f: float, tx: float, ty: float, tz: float) -> Allocation:
        g = self.geometry
        raw = g.unmix((f, tx, ty, tz))
        u = tuple(_clamp(x, g.u_min, g.u_max) for x in raw)
        return _result_from_u(g, u, f, tx, ty, tz, u != raw)


def _result_from_u(
    g: Geometry, u: tuple[float, ...], f: float, tx: float, ty: float, tz: float, touched: bool
) -> Allocation:
    if not touched:
        return Allocation(f, (tx, ty, tz), u, False, False, False)
    hf, htx, hty, htz = g.mix(u)
    return Allocation(
        hf,
        (htx, hty, htz),
        u,
        _changed(htx, tx) or _changed(hty, ty),
        _changed(hf, f),
        _changed(htz, tz),
    )


class SequentialDesaturation:
    """PX4's sequential desaturation (control_allocator), MC_AIRMODE 0, 1 or 2.

    Mixing uses B⁻¹'s columns (the physical pseudo-inverse); a control's desaturation shifts the set point along
    its column by the gain that unsaturates the actuators (the most negative plus the most positive correction
    any saturated actuator needs), applied once and then half again.

    * airmode 0: mix thrust, roll, pitch; desaturate along thrust (reduce only), then roll, then pitch; add yaw
      with 15 % temporary upper headroom, desaturate along yaw, then along thrust (reduce only).
    * airmode 1: as 0 but the first thrust desaturation may also raise thrust.
    * airmode 2: mix everything, desaturate along thrust (both ways), then along yaw.

    The output is clipped to [u_min, u_max] at the end.
    """

    __slots__ = ("airmode", "cols", "geometry")

    def __init__(self, geometry: Geometry, airmode: int = 0) -> None:
        if airmode not in (0, 1, 2):
            raise ValueError(f"MC_AIRMODE must be 0, 1 or 2, got {airmode!r}")
        self.geometry = geometry
        self.airmode = airmode
        inv = geometry.B_inv
        self.cols = tuple(tuple(inv[i][c] for i in range(4)) for c in range(4))  # columns f, τx, τy, τz

    @staticmethod
    def _gain(sp: list[float], vec: tuple[float, ...], lo: float, hi: float) -> float:
        k_min = 0.0
        k_max = 0.0
        for x, d in zip(sp, vec, strict=True):
            if abs(d) < 1e-9:
                continue
            if x < lo:
                k = (lo - x) / d
                k_min, k_max = min(k_min, k), max(k_max, k)
            if x > hi:
                k = (hi - x) / d
                k_min, k_max = min(k_min, k), max(k_max, k)
        return k_min + k_max

    def _desaturate(self, sp: list[float], vec: tuple[float, ...], hi: float, reduce_only: bool = False) -> None:
        """Shift ``sp`` along ``vec`` by the desaturation gain, then by half the gain that is left, as PX4's
        desaturateActuators. ``reduce_only`` (thrust, airmode 0): skip when the first gain would raise thrust;
        the second, half gain is applied whatever its sign (as PX4 does)."""
        lo = self.geometry.u_min
        k = self._gain(sp, vec, lo, hi)
        if reduce_only and k > 0.0:
            return
        for i in range(4):
            sp[i] += k * vec[i]
        k = 0.5 * self._gain(sp, vec, lo, hi)
        for i in range(4):
            sp[i] += k * vec[i]

    def __call__(self, f: float, tx: float, ty: float, tz: float) -> Allocation:
        g = self.geometry
        cf, cx, cy, cz = self.cols
        hi = g.u_max
        if self.airmode == 2:
            sp = [cf[i] * f + cx[i] * tx + cy[i] * ty + cz[i] * tz for i in range(4)]
            self._desaturate(sp, cf, hi)
            self._desaturate(sp, cz, hi)
        else:
            sp = [cf[i] * f + cx[i] * tx + cy[i] * ty for i in range(4)]
            if self.airmode == 0:
                self._desaturate(sp, cf, hi, reduce_only=True)
                self._desaturate(sp, cx, hi)
                self._desaturate(sp, cy, hi)
            else:
                self._desaturate(sp, cf, hi)
            for i in range(4):  # mix yaw
                sp[i] += cz[i] * tz
            self._desaturate(sp, cz, hi + 0.15 * (hi - g.u_min))
            self._desaturate(sp, cf, hi, reduce_only=True)
        u = tuple(_clamp(x, g.u_min, hi) for x in sp)
        return _result_from_u(g, u, f, tx, ty, tz, True)


def make_allocator(geometry: Geometry, kind: str = "prioritized", airmode: int = 0) -> Allocator:
    """The allocator named ``kind`` ("prioritized", "clip" or "px4") for ``geometry``.

    "prioritized" uses the printed (41)-(47) for the paper's plus layout and :class:`Prioritized` otherwise.
    """
    if kind == "prioritized":
        return PlusPrioritized(geometry) if geometry.is_paper_plus() else Prioritized(geometry)
    if kind == "clip":
        return Clip(geometry)
    if kind == "px4":
        return SequentialDesaturation(geometry, airmode)
    raise ValueError(f"unknown allocation {kind!r}: choose one of {', '.join(ALLOCATORS)}")
