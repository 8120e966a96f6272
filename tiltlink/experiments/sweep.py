"""Beyond the paper: the almost-global convergence claim (Sec. IV-B (ii), (iv)) on N random initial conditions.

Initial attitude errors uniform on S³, initial body rates uniform in a ball of radius ``w_max`` [rad/s]
(seeded), set point q_d = identity, ω_d = 0. The attitude equations (11)-(12) are integrated by RK4 at 1 kHz,
torque held over each step, by the compiled kernel (:mod:`tiltlink.control.kernel`, through
:mod:`tiltlink.experiments.montecarlo`: in-process over all cores, or on a Dask cluster); :func:`simulate_numpy`
is the NumPy batch path (:mod:`tiltlink.control.batch`) it reproduces bit for bit. Cases: both laws, without
saturation (torque applied as demanded) and with it (the prioritized allocation (41)-(47) at hover thrust for
both laws, so only the law differs). ``vary`` turns the sweep into a robustness map
(:mod:`tiltlink.experiments.robustness`).

The initial conditions, the cases and when a run counts as converged are
:mod:`tiltlink.experiments.convergence` (shared with the robustness map).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tiltlink.experiments import robustness
from tiltlink.experiments.common import Result, load
from tiltlink.experiments.convergence import CASES, TOL_DEG, initial_conditions, metrics, summarize
from tiltlink.experiments.montecarlo import (
    DEFAULT_CHUNK,
    Case,
    Plant,
    integrate_numpy,
    make_model,
    run_cases,
    run_chunk,
)
from tiltlink.experiments.runner import claim


def simulate_numpy(
    law: str,
    saturation: bool,
    q0: np.ndarray,
    w0: np.ndarray,
    cfg: Any,
    horizon: float,
    dt: float = 1e-3,
    progress: bool | None = False,
    plant: Plant | None = None,
) -> dict[str, np.ndarray]:
    """The NumPy batch path (:func:`tiltlink.experiments.montecarlo.integrate_numpy`): the reference the compiled
    kernel is held to, bit for bit. Returns :func:`summarize`'s per-run arrays. ``progress``: a bar of the steps on
    stderr (None: on a terminal only)."""
    model = make_model(cfg, horizon, dt, TOL_DEG)
    return summarize(integrate_numpy(model, Case(law, saturation, plant or Plant()), q0, w0, progress))


def simulate(
    law: str,
    saturation: bool,
    q0: np.ndarray,
    w0: np.ndarray,
    cfg: Any,
    horizon: float,
    dt: float = 1e-3,
    plant: Plant | None = None,
) -> dict[str, np.ndarray]:
    """The same as :func:`simulate_numpy` with the compiled kernel over all cores (the sweep's path)."""
    model = make_model(cfg, horizon, dt, TOL_DEG)
    raw = run_chunk(model, Case(law, saturation, plant or Plant()), q0, w0, parallel=True)
    return summarize(raw)


def run(
    quick: bool = False,
    config: str | None = None,
    n: int | None = None,
    seed: int = 0,
    w_max: float = 10.0,
    horizon: float | None = None,
    progress: bool | None = None,
    through: str = "process",
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int = DEFAULT_CHUNK,
    vary: list[str] | None = None,
    cases: list[str] | None = None,
    timeout: float = 10.0,
    **_: object,
) -> Result:
    """The sweep (or, with ``vary``, a robustness map: :mod:`tiltlink.experiments.robustness`); ``scheduler`` /
    ``workers``: on a Dask cluster (:mod:`tiltlink.experiments.montecarlo`). ``progress``: a bar on stderr (None:
    on a terminal only, :mod:`tiltlink.progress`)."""
    if through != "process":
        raise ValueError(f"sweep --through {through}: the sweep is vectorized in-process by design (N = 10 000 runs)")
    if n is not None and n < 1:
        raise ValueError(f"sweep -n must be >= 1, got {n}")
    cluster = {"scheduler": scheduler, "workers": workers, "chunk": chunk, "timeout": timeout}
    if vary:
        return robustness.run_map(vary, cases, quick=quick, config=config, n=n, seed=seed, w_max=w_max,
                                  horizon=horizon, progress=progress, **cluster)  # fmt: skip
    if cases:
        raise ValueError("sweep --cases goes with --vary (the plain sweep's claims need all four cases)")
    cfg, _params = load(config)
    n = n or (200 if quick else 10_000)
    horizon = horizon or (4.0 if quick else 10.0)
    q0, w0 = initial_conditions(n, seed, w_max)
    model = make_model(cfg, horizon, 1e-3, TOL_DEG)
    raw = run_cases(model, {k: Case(law, sat) for k, (law, sat) in CASES.items()}, q0, w0, progress=progress, **cluster)
    cases_out: dict[str, dict[str, float]] = {}
    extra: dict[str, Any] = {}
    notes = [f"N = {n}, seed {seed}, |w0| <= {w_max} rad/s, horizon {horizon} s at 1 kHz"]
    for name in CASES:
        r = summarize(raw[name])
        cases_out[name] = metrics(r)
        extra[name] = r["t_converge"]
        for i in np.nonzero(~r["converged"])[0][:10]:
            notes.append(f"{name}: run {i} did not converge: q0 = {np.round(q0[i], 4).tolist()}, "
                         f"w0 = {np.round(w0[i], 3).tolist()} rad/s; final red {r['red_deg'][i]:.2f} deg, "
                         f"yaw {r['yaw_deg'][i]:.2f} deg")  # fmt: skip
    p, c, ps, cs = (cases_out[k] for k in CASES)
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
    return Result("sweep", cases_out, claims, [], notes, extra)
