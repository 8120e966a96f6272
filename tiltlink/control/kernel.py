"""The convergence sweep's closed loop fused per vehicle and compiled with numba: law, allocation, RK4, check.

One call integrates N vehicles over a whole horizon; each vehicle runs its own loop over the steps with its state
in registers, four vehicles interleaved (:func:`run_serial` on one core, :func:`run_parallel` over the cores
with ``prange``). It is the same arithmetic as the NumPy batch path (:mod:`tiltlink.control.batch` as driven by
:func:`tiltlink.experiments.sweep.simulate_numpy`), written out in the same operation order, so the two agree
bit for bit (``tests/unit/experiments/test_sweep_kernel.py``); the one libm call that may differ is ``atan2`` in the
1° test (NumPy uses its own SIMD arctan2, at most 1 ulp away), reached only within 1e-9 of the tolerance.

Per step, for a set point q_d with ω_d = ω̇_d = 0 (the sweep's case):

* eq. (13) q_e = q_d ⊗ q⁻¹, (14) ω_e = 0 − ω;
* law 0: eq. (21) with (18), (20), (22), (23) (tilt-prioritized, printed form); law 1: eq. (35) (conventional);
* with ``saturation``: eqs. (41)-(47), the prioritized allocation of the plus layout (9) at the thrust ``f``;
* the plant: torque scaled per axis (a plant arm length or κ other than the controller's: τ_plant = B_plant
  B⁻¹ v̂ is diag(l_p/l, l_p/l, κ_p/κ) τ̂ for the plus layout), a first-order rotor lag solved exactly (the
  wrench is linear in the rotor thrusts, so lagging each rotor lags the torque; rotors start at hover, zero
  torque), and RK4 of (11)-(12) with the plant's inertia, the torque blended along the lag as in
  :mod:`sitl.dynamics` (stage 1: start, stages 2-3: half step, stage 4: end);
* q renormalized; then the 1° tests of φ_red and φ_yaw on the new q_e (13).

Compiled with ``cache=True`` (first call compiles, later processes load the cache) and the IEEE error model
(no fastmath, no contraction into FMA: the results do not depend on the CPU).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

__all__ = ["LAW_CONVENTIONAL", "LAW_TILT", "PLANT_COLUMNS", "run_parallel", "run_serial"]

LAW_TILT = 0
LAW_CONVENTIONAL = 1
PLANT_COLUMNS = ("J_x", "J_y", "J_z", "g_x", "g_y", "g_z", "lag_half", "lag_one")
"""Per-vehicle plant row: inertia [kg m²], torque scale per axis [-], lag factors exp(-dt/2T), exp(-dt/T)."""

_TINY = 2.0**-500
_SCALE = 2.0**600
_OPTS = {"cache": True, "error_model": "numpy", "fastmath": False, "nogil": True}


@njit(**_OPTS)
def _deriv(q0, q1, q2, q3, wx, wy, wz, tx, ty, tz, jx, jy, jz):  # type: ignore[no-untyped-def]
    """(11) q̇ = ½ [-q~ᵀ; q0 I + [q~]x] ω and (12) J ω̇ = Jω × ω + τ, in batch._deriv's operation order."""
    d0 = -0.5 * ((q1 * wx + q2 * wy) + q3 * wz)
    d1 = 0.5 * (q0 * wx + (q2 * wz - q3 * wy))
    d2 = 0.5 * (q0 * wy + (q3 * wx - q1 * wz))
    d3 = 0.5 * (q0 * wz + (q1 * wy - q2 * wx))
    hx, hy, hz = jx * wx, jy * wy, jz * wz
    ax = ((hy * wz - hz * wy) + tx) / jx
    ay = ((hz * wx - hx * wz) + ty) / jy
    az = ((hx * wy - hy * wx) + tz) / jz
    return d0, d1, d2, d3, ax, ay, az


@njit(**_OPTS)
def _error(d0, d1, d2, d3, q0, q1, q2, q3):  # type: ignore[no-untyped-def]
    """(13) q_e = q_d ⊗ q⁻¹ with the paper product (3), as batch.quat_mul(q_d, q * (1, -1, -1, -1))."""
    p0, p1, p2, p3 = q0, -q1, -q2, -q3
    e0 = d0 * p0 - d1 * p1 - d2 * p2 - d3 * p3
    e1 = d1 * p0 + d0 * p1 + d3 * p2 - d2 * p3
    e2 = d2 * p0 - d3 * p1 + d0 * p2 + d1 * p3
    e3 = d3 * p0 + d2 * p1 - d1 * p2 + d0 * p3
    return e0, e1, e2, e3


@njit(inline="always", **_OPTS)
def _step(k, st, pl, s, law, sat, ctl, alloc, f, dt, tol, lim2):  # type: ignore[no-untyped-def]
    """One control + physics step of one vehicle: ``st`` = (q (4), ω (3), plant torque (3), t_out, t_red, q_e (4)
    of q), ``pl`` = (q_d (4), plant row (8)), ``s`` = hypot(q_e0, q_e3) for the tilt law; returns the new ``st``."""
    q0, q1, q2, q3, wx, wy, wz, px, py, pz, last_out, last_red, e0, e1, e2, e3 = st
    d0, d1, d2, d3, jx, jy, jz, gx, gy, gz, a_half, a_one = pl
    lim_hi, lim_lo = lim2 * (1.0 + 1e-9), lim2 * (1.0 - 1e-9)
    kp_xy, kd_xy, kp_z, kd_z, cjx, cjy, cjz = ctl[0], ctl[1], ctl[2], ctl[3], ctl[4], ctl[5], ctl[6]
    l, kappa, tmax, f_lo, f_hi, z_lo, z_hi = alloc[0], alloc[1], alloc[2], alloc[3], alloc[4], alloc[5], alloc[6]
    h = 0.5 * dt
    h6 = dt / 6.0
    # ---- controller: (13) q_e (carried from the previous step's check: the same q, the same numbers), (14)
    ex, ey, ez = 0.0 - wx, 0.0 - wy, 0.0 - wz
    # τ_ff of (23) with ω̇_d = 0: J·0 − Jω × ω
    hx, hy, hz = cjx * wx, cjy * wy, cjz * wz
    fx = cjx * 0.0 - (hy * wz - hz * wy)
    fy = cjy * 0.0 - (hz * wx - hx * wz)
    fz = cjz * 0.0 - (hx * wy - hy * wx)
    sgn = 1.0 if e0 >= 0.0 else -1.0  # (22)
    if law == 0:
        # (18), (20): the split, with the core's singularity rule and exact rescaling of tiny q0, q3
        if s == 0.0:
            r1, r2, y3 = e1, e2, 0.0
        else:
            if s < _TINY:
                a0, a3 = e0 * _SCALE, e3 * _SCALE
                dd = math.hypot(a0, a3)
            else:
                a0, a3, dd = e0, e3, s  # e * 1.0 and hypot(e0, e3) again: the same numbers
            c0, c3 = a0 / dd, a3 / dd
            r1, r2, y3 = c0 * e1 - e2 * c3, c0 * e2 + e1 * c3, c3
        tx = (kp_xy * r1 + kd_xy * ex) + fx  # (21)
        ty = (kp_xy * r2 + kd_xy * ey) + fy
        tz = ((kp_z * sgn) * y3 + kd_z * ez) + fz
    else:
        tx = ((sgn * kp_xy) * e1 + kd_xy * ex) + fx  # (35)
        ty = ((sgn * kp_xy) * e2 + kd_xy * ey) + fy
        tz = ((sgn * kp_z) * e3 + kd_z * ez) + fz
    if sat:
        tx = min(max(tx, -tmax), tmax)  # (42)
        ty = min(max(ty, -tmax), tmax)  # (43)
        ax = abs(tx) / l
        ay = abs(ty) / l
        fh = min(max(f, (f_lo + ax) + ay), (f_hi - ax) - ay)  # (44)-(45)
        zmin = kappa * max((f_lo - fh) + 2.0 * ay, (z_lo + fh) + 2.0 * ax)  # (46)
        zmax = kappa * min((f_hi - fh) - 2.0 * ay, (z_hi + fh) - 2.0 * ax)
        tz = min(max(tz, zmin), zmax)  # (47)
    # ---- plant: torque scale, rotor lag (exact blend), RK4 of (11)-(12)
    cx, cy, cz = gx * tx, gy * ty, gz * tz
    if a_one != 0.0:
        ux, uy, uz = px - cx, py - cy, pz - cz
        ax1, ay1, az1 = px, py, pz
        axh, ayh, azh = cx + a_half * ux, cy + a_half * uy, cz + a_half * uz
        px, py, pz = cx + a_one * ux, cy + a_one * uy, cz + a_one * uz
        ax4, ay4, az4 = px, py, pz
    else:
        ax1 = axh = ax4 = cx
        ay1 = ayh = ay4 = cy
        az1 = azh = az4 = cz
    a0_, a1_, a2_, a3_, ab_x, ab_y, ab_z = _deriv(q0, q1, q2, q3, wx, wy, wz, ax1, ay1, az1, jx, jy, jz)
    b0_, b1_, b2_, b3_, bb_x, bb_y, bb_z = _deriv(
        q0 + h * a0_, q1 + h * a1_, q2 + h * a2_, q3 + h * a3_,
        wx + h * ab_x, wy + h * ab_y, wz + h * ab_z, axh, ayh, azh, jx, jy, jz,
    )  # fmt: skip
    c0_, c1_, c2_, c3_, cb_x, cb_y, cb_z = _deriv(
        q0 + h * b0_, q1 + h * b1_, q2 + h * b2_, q3 + h * b3_,
        wx + h * bb_x, wy + h * bb_y, wz + h * bb_z, axh, ayh, azh, jx, jy, jz,
    )  # fmt: skip
    g0_, g1_, g2_, g3_, gb_x, gb_y, gb_z = _deriv(
        q0 + dt * c0_, q1 + dt * c1_, q2 + dt * c2_, q3 + dt * c3_,
        wx + dt * cb_x, wy + dt * cb_y, wz + dt * cb_z, ax4, ay4, az4, jx, jy, jz,
    )  # fmt: skip
    n0 = q0 + h6 * ((a0_ + 2.0 * (b0_ + c0_)) + g0_)
    n1 = q1 + h6 * ((a1_ + 2.0 * (b1_ + c1_)) + g1_)
    n2 = q2 + h6 * ((a2_ + 2.0 * (b2_ + c2_)) + g2_)
    n3 = q3 + h6 * ((a3_ + 2.0 * (b3_ + c3_)) + g3_)
    wx = wx + h6 * ((ab_x + 2.0 * (bb_x + cb_x)) + gb_x)
    wy = wy + h6 * ((ab_y + 2.0 * (bb_y + cb_y)) + gb_y)
    wz = wz + h6 * ((ab_z + 2.0 * (bb_z + cb_z)) + gb_z)
    nn = math.sqrt(((n0 * n0 + n1 * n1) + n2 * n2) + n3 * n3)
    q0, q1, q2, q3 = n0 / nn, n1 / nn, n2 / nn, n3 / nn
    # ---- the 1° tests on the new attitude error (13)
    e0, e1, e2, e3 = _error(d0, d1, d2, d3, q0, q1, q2, q3)
    # the 1° tests of batch.reduced_angle / yaw_angle: 2 atan2(hypot(q1, q2), hypot(q0, q3)) and
    # 2 atan2(|q3|, |q0|) >= tol; away from the bound (by 1e-9 relative) the squares vs tan²(tol/2) decide
    t = (k + 1) * dt
    r2, s2 = e1 * e1 + e2 * e2, e0 * e0 + e3 * e3
    y2, x2 = e3 * e3, e0 * e0
    red_hi, red_lo = r2 > s2 * lim_hi, r2 < s2 * lim_lo
    yaw_hi, yaw_lo = y2 > x2 * lim_hi, y2 < x2 * lim_lo
    if (red_hi or red_lo) and (yaw_hi or yaw_lo):  # clear of both bounds: no atan2 (the common case)
        red_out, out = red_hi, red_hi or yaw_hi
    else:
        red_out = 2.0 * math.atan2(math.hypot(e1, e2), math.hypot(e0, e3)) >= tol
        out = red_out or 2.0 * math.atan2(abs(e3), abs(e0)) >= tol
    last_red = t if red_out else last_red
    last_out = t if out else last_out
    return (q0, q1, q2, q3, wx, wy, wz, px, py, pz, last_out, last_red, e0, e1, e2, e3)


@njit(**_OPTS)
def _load(i, q_init, w_init, q_d, plant):  # type: ignore[no-untyped-def]
    st = (q_init[i, 0], q_init[i, 1], q_init[i, 2], q_init[i, 3], w_init[i, 0], w_init[i, 1], w_init[i, 2],
          0.0, 0.0, 0.0, 0.0, 0.0)  # plant torque 0: rotors at hover at t = 0  # fmt: skip
    pl = (q_d[i, 0], q_d[i, 1], q_d[i, 2], q_d[i, 3], plant[i, 0], plant[i, 1], plant[i, 2], plant[i, 3],
          plant[i, 4], plant[i, 5], plant[i, 6], plant[i, 7])  # fmt: skip
    e = _error(pl[0], pl[1], pl[2], pl[3], st[0], st[1], st[2], st[3])
    return (*st, *e), pl


@njit(**_OPTS)
def _store(i, st, q_out, w_out, t_out, t_red):  # type: ignore[no-untyped-def]
    q_out[i, 0], q_out[i, 1], q_out[i, 2], q_out[i, 3] = st[0], st[1], st[2], st[3]
    w_out[i, 0], w_out[i, 1], w_out[i, 2] = st[4], st[5], st[6]
    t_out[i] = st[10]
    t_red[i] = st[11]


@njit(**_OPTS)
def _run_quad(j, q_init, w_init, q_d, law, sat, ctl, alloc, plant, f, dt, steps, tol, lim2, q_out, w_out, t_out, t_red):  # type: ignore[no-untyped-def]
    """Vehicles 4j .. 4j + 3 over ``steps`` steps, interleaved (the rest one by one at the end): four independent
    dependency chains keep the core busy. (18)'s hypot(q0, q3) of the four is called back to back before the
    four steps, so the register spills of a libm call happen once per iteration, not once per vehicle."""
    n = q_init.shape[0]
    i = 4 * j
    if i + 3 < n:
        sa, pa = _load(i, q_init, w_init, q_d, plant)
        sb, pb = _load(i + 1, q_init, w_init, q_d, plant)
        sc, pc = _load(i + 2, q_init, w_init, q_d, plant)
        sd, pd = _load(i + 3, q_init, w_init, q_d, plant)
        for k in range(steps):
            ha = math.hypot(sa[12], sa[15]) if law == 0 else 0.0
            hb = math.hypot(sb[12], sb[15]) if law == 0 else 0.0
            hc = math.hypot(sc[12], sc[15]) if law == 0 else 0.0
            hd = math.hypot(sd[12], sd[15]) if law == 0 else 0.0
            sa = _step(k, sa, pa, ha, law, sat, ctl, alloc, f, dt, tol, lim2)
            sb = _step(k, sb, pb, hb, law, sat, ctl, alloc, f, dt, tol, lim2)
            sc = _step(k, sc, pc, hc, law, sat, ctl, alloc, f, dt, tol, lim2)
            sd = _step(k, sd, pd, hd, law, sat, ctl, alloc, f, dt, tol, lim2)
        _store(i, sa, q_out, w_out, t_out, t_red)
        _store(i + 1, sb, q_out, w_out, t_out, t_red)
        _store(i + 2, sc, q_out, w_out, t_out, t_red)
        _store(i + 3, sd, q_out, w_out, t_out, t_red)
    else:
        for m in range(i, n):
            sa, pa = _load(m, q_init, w_init, q_d, plant)
            for k in range(steps):
                ha = math.hypot(sa[12], sa[15]) if law == 0 else 0.0
                sa = _step(k, sa, pa, ha, law, sat, ctl, alloc, f, dt, tol, lim2)
            _store(m, sa, q_out, w_out, t_out, t_red)


@njit(**_OPTS)
def run_serial(q_init, w_init, q_d, law, sat, ctl, alloc, plant, f, dt, steps, tol, lim2, q_out, w_out, t_out, t_red):  # type: ignore[no-untyped-def]
    """All vehicles on the calling thread (a Dask task, or one core)."""
    for j in range((q_init.shape[0] + 3) // 4):
        _run_quad(j, q_init, w_init, q_d, law, sat, ctl, alloc, plant, f, dt, steps, tol, lim2, q_out, w_out, t_out,
                  t_red)  # fmt: skip


@njit(parallel=True, **_OPTS)
def run_parallel(q_init, w_init, q_d, law, sat, ctl, alloc, plant, f, dt, steps, tol, lim2, q_out, w_out, t_out, t_red):  # type: ignore[no-untyped-def]
    """All vehicles over numba's threads (``prange``; each vehicle is independent, so the result is the same).
    The index goes to ``_run_quad`` as int64, as from ``run_serial``: prange's is uint64, and a second type
    would compile the whole fused loop a second time (as long as the first compile)."""
    for j in prange((q_init.shape[0] + 3) // 4):
        _run_quad(np.int64(j), q_init, w_init, q_d, law, sat, ctl, alloc, plant, f, dt, steps, tol, lim2, q_out, w_out,
                  t_out, t_red)  # fmt: skip


def empty_outputs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(q (n, 4), ω (n, 3), t_out (n,), t_red (n,)) to be filled by a run."""
    return np.empty((n, 4)), np.empty((n, 3)), np.empty(n), np.empty(n)
