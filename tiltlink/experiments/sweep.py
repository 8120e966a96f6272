"""Beyond the paper: the almost-global convergence claim (Sec. IV-B (ii), (iv)) on N random initial conditions.

Initial attitude errors uniform on S³, initial body rates uniform in a ball of radius ``w_max`` [rad/s]
(seeded), set point q_d = identity, ω_d = 0. The attitude equations (11)-(12) are integrated for all N vehicles
at once (:mod:`tiltlink.control.batch`, RK4 at 1 kHz, torque held over each step). Cases: both laws, without
saturation (torque applied as demanded) and with it (the prioritized allocation (41)-(47) at hover thrust for
both laws, so only the law differs).

A run counts as converged when, at the end of the horizon, φ_red < 1°, φ_yaw < 1° and |ω| < 0.05 rad/s; its
time-to-converge is the time after which φ_red and φ_yaw both stay below 1° (``t_converge_*``), or φ_red alone
(``t_red_converge_*``).
"""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

from tiltlink.control import batch as vz
from tiltlink.experiments.common import Result, load
from tiltlink.experiments.runner import claim

CASES = {  # name: (law, saturation)
    "proposed": ("tilt", False),
    "conventional": ("conventional", False),
    "proposed_sat": ("tilt", True),
    "conventional_sat": ("conventional", True),
}
TOL_DEG = 1.0
W_TOL = 0.05  # [rad/s]


def initial_conditions(n: int, seed: int, w_max: float) -> tuple[np.ndarray, np.ndarray]:
    """``n`` attitudes uniform on S³ and rates uniform in the ball |ω| <= w_max [rad/s]."""
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    w = d * (w_max * rng.uniform(size=(n, 1)) ** (1.0 / 3.0))
    return q, w


def simulate(
    law: str,
    saturation: bool,
    q0: np.ndarray,
    w0: np.ndarray,
    cfg: Any,
    horizon: float,
    dt: float = 1e-3,
    progress: str | None = None,
) -> dict[str, np.ndarray]:
    """Integrate all runs; returns final states and per-run time-to-converge [s] (inf if never)."""
    g = cfg.geometry
    batch = vz.tilt_prioritized if law == "tilt" else vz.conventional
    q, w = q0.copy(), w0.copy()
    n = len(q)
    q_d = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    f = np.full(n, cfg.hover_thrust)
    tol = np.radians(TOL_DEG)
    last_out = np.zeros(n)  # last time the run was outside the tolerance
    last_red = np.zeros(n)  # ... the reduced attitude alone
    steps = round(horizon / dt)
    for k in range(steps):
        tau = batch(q, w, q_d, cfg.attitude, cfg.inertia)
        if saturation:
            _, tau, _ = vz.allocate_plus(f, tau, g.arm_length, g.kappa, g.u_min, g.u_max)
        q, w = vz.rk4_attitude(q, w, tau, cfg.inertia, dt)
        q_e = vz.attitude_error(q, q_d)
        red_out = vz.reduced_angle(q_e) >= tol
        out = red_out | (vz.yaw_angle(q_e) >= tol)
        last_out[out] = (k + 1) * dt
        last_red[red_out] = (k + 1) * dt
        if progress and (k % max(1, steps // 50) == 0 or k == steps - 1):
            done = (k + 1) / steps
            bar = "#" * int(30 * done)
            print(f"\r{progress:<18} [{bar:<30}] {100 * done:5.1f}%", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    q_e = vz.attitude_error(q, q_d)
    red, yaw = np.degrees(vz.reduced_angle(q_e)), np.degrees(vz.yaw_angle(q_e))
    converged = (red < TOL_DEG) & (yaw < TOL_DEG) & (np.linalg.norm(w, axis=1) < W_TOL)
    t_conv = np.where(converged, last_out, np.inf)
    t_red = np.where(converged, last_red, np.inf)
    return {
        "converged": converged,
        "t_converge": t_conv,
        "t_red_converge": t_red,
        "red_deg": red,
        "yaw_deg": yaw,
        "w": w,
    }


def run(
    quick: bool = False,
    config: str | None = None,
    n: int | None = None,
    seed: int = 0,
    w_max: float = 10.0,
    horizon: float | None = None,
    progress: bool = True,
    through: str = "process",
    **_: object,
) -> Result:
    if through != "process":
        raise ValueError(f"sweep --through {through}: the sweep is vectorized in-process by design (N = 10 000 runs)")
    cfg, _params = load(config)
    n = n or (200 if quick else 10_000)
    horizon = horizon or (4.0 if quick else 10.0)
    q0, w0 = initial_conditions(n, seed, w_max)
    cases: dict[str, dict[str, float]] = {}
    extra: dict[str, Any] = {}
    notes = [f"N = {n}, seed {seed}, |w0| <= {w_max} rad/s, horizon {horizon} s at 1 kHz"]
    for name, (law, sat) in CASES.items():
        r = simulate(law, sat, q0, w0, cfg, horizon, progress=name if progress and sys.stderr.isatty() else None)
        ok = r["converged"]
        extra[name] = r["t_converge"]
        t = r["t_converge"][ok]
        cases[name] = {
            "converged_fraction": float(ok.mean()),
            "t_converge_p50_s": float(np.percentile(t, 50)) if len(t) else float("inf"),
            "t_converge_p95_s": float(np.percentile(t, 95)) if len(t) else float("inf"),
            "t_converge_max_s": float(t.max()) if len(t) else float("inf"),
            "t_red_converge_p50_s": float(np.percentile(r["t_red_converge"][ok], 50)) if len(t) else float("inf"),
            "t_red_converge_p95_s": float(np.percentile(r["t_red_converge"][ok], 95)) if len(t) else float("inf"),
            "n_not_converged": float((~ok).sum()),
        }
        for i in np.nonzero(~ok)[0][:10]:
            notes.append(f"{name}: run {i} did not converge: q0 = {np.round(q0[i], 4).tolist()}, "
                         f"w0 = {np.round(w0[i], 3).tolist()} rad/s; final red {r['red_deg'][i]:.2f} deg, "
                         f"yaw {r['yaw_deg'][i]:.2f} deg")  # fmt: skip
    p, c, ps, cs = (cases[k] for k in CASES)
    claims = [
        claim("Sec. IV-B (ii)/(iv): the proposed law converges from almost all initial conditions, no saturation "
              "(value: converged fraction)", p["converged_fraction"], p["converged_fraction"] == 1.0),
        claim("... and with saturation, prioritized allocation (value: converged fraction; beyond the paper's "
              "proof)", ps["converged_fraction"], ps["converged_fraction"] == 1.0),
        claim("The conventional law (35) also converges, no saturation (value: converged fraction)",
              c["converged_fraction"], c["converged_fraction"] == 1.0),
        claim("... and with saturation (value: converged fraction)",
              cs["converged_fraction"], cs["converged_fraction"] == 1.0),
        claim("Sec. IV-C: the reduced attitude typically converges faster with the proposed law "
              "(value: median time to red. err < 1 deg, conventional - proposed [s])",
              c["t_red_converge_p50_s"] - p["t_red_converge_p50_s"],
              p["t_red_converge_p50_s"] < c["t_red_converge_p50_s"]),
        claim("... at the expense of the yaw: the full error converges later with the proposed law "
              "(value: median time to both < 1 deg, proposed - conventional [s])",
              p["t_converge_p50_s"] - c["t_converge_p50_s"], p["t_converge_p50_s"] > c["t_converge_p50_s"]),
    ]  # fmt: skip
    return Result("sweep", cases, claims, [], notes, extra)
