"""The convergence sweep's definitions, shared by the plain sweep (:mod:`tiltlink.experiments.sweep`) and the
robustness map (:mod:`tiltlink.experiments.robustness`): the four cases, the random initial conditions, and the
per-run verdicts and per-case numbers.

A run counts as converged when, at the end of the horizon, φ_red < 1°, φ_yaw < 1° and |ω| < 0.05 rad/s; its
time-to-converge is the time after which φ_red and φ_yaw both stay below 1° (``t_converge_*``), or φ_red alone
(``t_red_converge_*``).
"""

from __future__ import annotations

import numpy as np

from tiltlink.control import batch as vz
from tiltlink.experiments.montecarlo import Raw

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


def summarize(raw: Raw) -> dict[str, np.ndarray]:
    """Per-run verdicts from the final states: converged (φ_red, φ_yaw < 1° and |ω| < 0.05 rad/s at the end),
    time to converge [s] (inf if not), final angles [deg] and rates."""
    q, w = raw.q, raw.w
    q_d = np.tile([1.0, 0.0, 0.0, 0.0], (len(q), 1))
    q_e = vz.attitude_error(q, q_d)
    red, yaw = np.degrees(vz.reduced_angle(q_e)), np.degrees(vz.yaw_angle(q_e))
    converged = (red < TOL_DEG) & (yaw < TOL_DEG) & (np.linalg.norm(w, axis=1) < W_TOL)
    return {
        "converged": converged,
        "t_converge": np.where(converged, raw.t_out, np.inf),
        "t_red_converge": np.where(converged, raw.t_red, np.inf),
        "red_deg": red,
        "yaw_deg": yaw,
        "w": w,
    }


def metrics(r: dict[str, np.ndarray]) -> dict[str, float]:
    """A case's numbers from :func:`summarize`'s arrays."""
    ok = r["converged"]
    t = r["t_converge"][ok]
    tr = r["t_red_converge"][ok]
    inf = float("inf")
    return {
        "converged_fraction": float(ok.mean()),
        "t_converge_p50_s": float(np.percentile(t, 50)) if len(t) else inf,
        "t_converge_p95_s": float(np.percentile(t, 95)) if len(t) else inf,
        "t_converge_max_s": float(t.max()) if len(t) else inf,
        "t_red_converge_p50_s": float(np.percentile(tr, 50)) if len(t) else inf,
        "t_red_converge_p95_s": float(np.percentile(tr, 95)) if len(t) else inf,
        "n_not_converged": float((~ok).sum()),
    }
