"""Robustness maps (beyond the paper): the convergence sweep over a grid of plant parameters.

``tiltlink experiment sweep --vary inertia=0.7:1.3:7 --vary rotor_lag=0:0.05:6`` runs the sweep's initial
conditions (the same draw in every cell) for each case in each grid cell, with the *plant* varied and the
controller keeping the config's model, and reports per cell and law the converged fraction and the time to
converge (p50, p95): as JSON (``map``), Markdown tables (:func:`markdown`) and a heat map (:func:`plot_map`).

Keys (``KEY=LO:HI:N`` for N values from LO to HI, or ``KEY=A,B,C``); a key may be given by its config name:

========================================  ==================================================================
``inertia`` (``vehicle.inertia``)         factor on the plant's J_xx, J_yy, J_zz
``inertia_xy`` / ``inertia_z``            factor on J_xx and J_yy / on J_zz (multiplies ``inertia``)
``rotor_lag`` (``rotors.time_constant``)  first-order rotor time constant of the plant [s] (config: ideal, 0)
``arm_length`` (``rotors.arm_length``)    factor on the plant's arm length: roll/pitch torque per thrust
``kappa`` (``rotors.kappa``)              factor on the plant's κ: yaw torque per thrust
========================================  ==================================================================

Mass and gravity do not enter the attitude plant (the allocation asks for hover thrust either way), so they
are not keys.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tiltlink.experiments import convergence
from tiltlink.experiments.common import Result, load
from tiltlink.experiments.montecarlo import DEFAULT_CHUNK, Case, Plant, make_model, run_cases
from tiltlink.experiments.runner import claim

__all__ = ["KEYS", "map_json", "markdown", "parse_vary", "plant_for", "plot_map", "run_map", "tables"]

KEYS = {
    "inertia": "factor on the plant's J_xx, J_yy, J_zz",
    "inertia_xy": "factor on the plant's J_xx, J_yy",
    "inertia_z": "factor on the plant's J_zz",
    "rotor_lag": "plant rotor time constant [s]",
    "arm_length": "factor on the plant's arm length",
    "kappa": "factor on the plant's kappa",
}
ALIASES = {
    "vehicle.inertia": "inertia",
    "rotors.time_constant": "rotor_lag",
    "time_constant": "rotor_lag",
    "rotors.arm_length": "arm_length",
    "rotors.kappa": "kappa",
}
MAX_VALUES = 1000  # per key: a typo such as 0:1:10000 is refused instead of queued for hours


def _number(key: str, text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise ValueError(f"--vary {key}: {text!r} is not a number") from None
    if not math.isfinite(x):
        raise ValueError(f"--vary {key}: {text!r} is not finite")
    return x


def parse_vary(specs: Sequence[str]) -> dict[str, list[float]]:
    """``["inertia=0.7:1.3:7", "rotor_lag=0,0.01"]`` -> {key: values} in the given order (values rounded to 10
    significant digits, so 0.7:1.3:7 has exactly 1.0 in it)."""
    axes: dict[str, list[float]] = {}
    for spec in specs:
        name, sep, text = spec.partition("=")
        key = ALIASES.get(name.strip(), name.strip())
        if not sep or not text.strip():
            raise ValueError(f"--vary {spec!r}: expected KEY=LO:HI:N or KEY=A,B,... (keys: {', '.join(KEYS)})")
        if key not in KEYS:
            raise ValueError(f"--vary {name!r}: not a plant key (keys: {', '.join(KEYS)}; also "
                             f"{', '.join(ALIASES)})")  # fmt: skip
        if key in axes:
            raise ValueError(f"--vary {key} given twice")
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError(f"--vary {key}={text}: expected LO:HI:N")
            lo, hi = _number(key, parts[0]), _number(key, parts[1])
            try:
                count = int(parts[2])
            except ValueError:
                raise ValueError(f"--vary {key}={text}: N must be an integer, got {parts[2]!r}") from None
            if not 1 <= count <= MAX_VALUES:
                raise ValueError(f"--vary {key}={text}: N must be within 1..{MAX_VALUES}")
            values = [lo] if count == 1 else [float(v) for v in np.linspace(lo, hi, count)]
        else:
            values = [_number(key, v) for v in text.split(",")]
        values = [float(f"{v:.10g}") for v in values]
        for v in values:
            if key == "rotor_lag" and v < 0.0:
                raise ValueError(f"--vary rotor_lag: must be >= 0 s, got {v:g}")
            if key != "rotor_lag" and v <= 0.0:
                raise ValueError(f"--vary {key}: a factor must be > 0, got {v:g}")
        if len(set(values)) != len(values):
            raise ValueError(f"--vary {key}: repeated values {values}")
        axes[key] = values
    if not axes:
        raise ValueError("--vary: give at least one KEY=...")
    return axes


def plant_for(cell: dict[str, float]) -> Plant:
    """The plant of one grid cell ({key: value}); keys not in the cell keep the ideal value."""
    j = [1.0, 1.0, 1.0]
    for axis, idx in (("inertia", (0, 1, 2)), ("inertia_xy", (0, 1)), ("inertia_z", (2,))):
        for i in idx:
            j[i] *= cell.get(axis, 1.0)
    return Plant(inertia=(j[0], j[1], j[2]), arm_length=cell.get("arm_length", 1.0), kappa=cell.get("kappa", 1.0),
                 rotor_lag=cell.get("rotor_lag", 0.0))  # fmt: skip


def _label(cell: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in cell.items())


def run_map(
    vary: Sequence[str],
    cases: Sequence[str] | None = None,
    quick: bool = False,
    config: str | None = None,
    n: int | None = None,
    seed: int = 0,
    w_max: float = 10.0,
    horizon: float | None = None,
    progress: bool | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    chunk: int = DEFAULT_CHUNK,
    timeout: float = 10.0,
) -> Result:
    """The map: every case of ``cases`` (default: the sweep's four) in every cell of the ``vary`` grid."""
    axes = parse_vary(vary)
    names = list(cases) if cases else list(convergence.CASES)
    unknown = [c for c in names if c not in convergence.CASES]
    if unknown:
        raise ValueError(f"--cases {', '.join(unknown)}: unknown (choose from {', '.join(convergence.CASES)})")
    cfg, _params = load(config)
    n = n or (50 if quick else 1000)
    horizon = horizon or (4.0 if quick else 10.0)
    q0, w0 = convergence.initial_conditions(n, seed, w_max)
    cells = [dict(zip(axes, values, strict=True)) for values in itertools.product(*axes.values())]
    jobs: dict[str, Case] = {}
    for cell in cells:
        for name in names:
            law, sat = convergence.CASES[name]
            jobs[f"{name} | {_label(cell)}"] = Case(law, sat, plant_for(cell))
    model = make_model(cfg, horizon, 1e-3, convergence.TOL_DEG)
    raw = run_cases(model, jobs, q0, w0, chunk, scheduler, workers, progress, timeout)
    results: dict[str, dict[str, float]] = {}
    rows: list[dict[str, Any]] = []
    for cell in cells:
        for name in names:
            key = f"{name} | {_label(cell)}"
            m = convergence.metrics(convergence.summarize(raw[key]))
            results[key] = m
            rows.append({"case": name, **cell, **m})
    grid = {
        "axes": axes,
        "keys": {k: KEYS[k] for k in axes},
        "cases": names,
        "n": n,
        "seed": seed,
        "w_max": w_max,
        "horizon_s": horizon,
        "config": cfg.name,
        "cells": rows,
    }
    notes = [f"N = {n} per cell and case (the same initial conditions in every cell), seed {seed}, |w0| <= {w_max} "
             f"rad/s, horizon {horizon} s at 1 kHz; {len(cells)} cells x {len(names)} cases = "
             f"{len(cells) * len(names) * n} runs",
             "the controller keeps the config's model (" + cfg.name + "); the plant gets the cell's values: "
             + "; ".join(f"{k}: {KEYS[k]}" for k in axes)]  # fmt: skip
    return Result("sweep-map", results, _claims(rows, list(axes)), [], notes, {"map": grid})


def _claims(rows: list[dict[str, Any]], keys: list[str]) -> list[dict[str, Any]]:
    """The ideal-plant cell, if in the grid, converges everywhere (as the sweep); and Sec. IV-C over the grid, for
    each law pair mapped: the proposed law's reduced attitude converges faster (p95) and it converges from at
    least as many runs as the conventional law, in every cell."""
    ideal = [r for r in rows if all(r[k] == (0.0 if k == "rotor_lag" else 1.0) for k in keys)]
    out = []
    for r in ideal:
        text = f"the ideal-plant cell converges from every initial condition, {r['case']} (value: converged fraction)"
        out.append(claim(text, r["converged_fraction"], r["converged_fraction"] == 1.0))
    cells: dict[tuple[float, ...], dict[str, dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault(tuple(r[k] for k in keys), {})[r["case"]] = r
    for p, c in (("proposed", "conventional"), ("proposed_sat", "conventional_sat")):
        pairs = [(v[p], v[c]) for v in cells.values() if p in v and c in v]
        if not pairs:
            continue
        gaps = [b["t_red_converge_p95_s"] - a["t_red_converge_p95_s"] for a, b in pairs]
        margin = min((g for g in gaps if not math.isnan(g)), default=math.nan)  # nan: neither converged there
        text = (
            f"Sec. IV-C over the grid: {p}'s reduced attitude converges faster than {c}'s in every cell (value: "
            "smallest margin of the p95 time to red. err < 1 deg [s])"
        )
        out.append(claim(text, margin, margin > 0.0))
        lead = min(a["converged_fraction"] - b["converged_fraction"] for a, b in pairs)
        out.append(claim(f"... and {p} converges from at least as many runs as {c} in every cell (value: smallest "
                         "converged-fraction difference)", lead, lead >= 0.0))  # fmt: skip
    return out


def map_json(result: Result) -> dict[str, Any]:
    """``--json`` for a map: the usual cases and claims, and the grid (``map``)."""
    out = result.as_json()
    grid = dict(result.extra["map"])
    grid["cells"] = [{k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in r.items()}
                     for r in grid["cells"]]  # fmt: skip
    out["map"] = grid
    return out


def _fmt_cell(r: dict[str, Any]) -> str:
    frac = 100.0 * r["converged_fraction"]
    head = f"{frac:.0f} %" if frac in (0.0, 100.0) else f"{frac:.2f} %"
    if not math.isfinite(r["t_converge_p50_s"]):
        return head
    return (f"{head} · {r['t_converge_p50_s']:.2f} / {r['t_converge_p95_s']:.2f} · "
            f"{r['t_red_converge_p50_s']:.2f} / {r['t_red_converge_p95_s']:.2f}")  # fmt: skip


def markdown(result: Result, command: str) -> str:
    """The map as Markdown: the command, notes and claims, then :func:`tables`."""
    lines = [f"### {result.name}", "", f"`{command}`", ""]
    lines += [f"- {n}" for n in result.notes]
    lines += [
        "- each entry: converged fraction · time to converge (reduced and yaw error < 1°) p50 / p95 [s] · "
        "time to converge of the reduced attitude alone (the tilt) p50 / p95 [s]",
        "",
    ]
    if result.claims:
        lines += ["| | value | claim |", "|---|---:|---|"]
        for c in result.claims:
            lines.append(f"| {'PASS' if c['pass'] else '**FAIL**'} | {c['value']:.4g} | {c['claim']} |")
        lines.append("")
    return "\n".join(lines) + "\n" + tables(result)


def tables(result: Result) -> str:
    """Per case a grid (two keys: rows the first, columns the second) or one list of cells (any other count);
    each entry is the converged fraction · t_converge p50 / p95 · t_red_converge p50 / p95 [s]."""
    grid = result.extra["map"]
    axes: dict[str, list[float]] = grid["axes"]
    keys = list(axes)
    lines: list[str] = []
    by_case: dict[str, list[dict[str, Any]]] = {}
    for r in grid["cells"]:
        by_case.setdefault(r["case"], []).append(r)
    if len(keys) == 2:
        k0, k1 = keys
        for case, rows in by_case.items():
            lookup = {(r[k0], r[k1]): r for r in rows}
            lines += [f"**{case}** (rows: {k0}, {KEYS[k0]}; columns: {k1}, {KEYS[k1]})", ""]
            lines.append(f"| {k0} \\ {k1} | " + " | ".join(f"{v:g}" for v in axes[k1]) + " |")
            lines.append("|---:|" + "---:|" * len(axes[k1]))
            for a in axes[k0]:
                lines.append(f"| {a:g} | " + " | ".join(_fmt_cell(lookup[(a, b)]) for b in axes[k1]) + " |")
            lines.append("")
    else:
        cases = list(by_case)
        lines.append("| " + " | ".join(keys) + " | " + " | ".join(cases) + " |")
        lines.append("|" + "---:|" * (len(keys) + len(cases)))
        per_cell: dict[tuple[float, ...], dict[str, dict[str, Any]]] = {}
        for r in grid["cells"]:
            per_cell.setdefault(tuple(r[k] for k in keys), {})[r["case"]] = r
        for cell, rs in per_cell.items():
            lines.append("| " + " | ".join(f"{v:g}" for v in cell) + " | "
                         + " | ".join(_fmt_cell(rs[c]) for c in cases) + " |")  # fmt: skip
        lines.append("")
    return "\n".join(lines)


#: the sweep's cases in words (figure titles and legends)
CASE_WORDS = {
    "proposed": "proposed law (21), no saturation",
    "conventional": "conventional law (35), no saturation",
    "proposed_sat": "proposed law + prioritized allocation",
    "conventional_sat": "conventional law + prioritized allocation",
}


def plot_map(result: Result, path: str) -> None:
    """Heat maps (two keys) or curves (one key): converged fraction, t_converge p50 and p95, t_red_converge p95 per
    case (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = result.extra["map"]
    axes: dict[str, list[float]] = grid["axes"]
    keys = list(axes)
    if len(keys) > 2:
        raise ValueError(f"--plot draws a map of one or two --vary keys, not {len(keys)} (the JSON has them all)")
    cases: list[str] = grid["cases"]
    metrics = [("converged_fraction", "converged fraction"),
               ("t_converge_p50_s", "median time to converge [s]"),
               ("t_converge_p95_s", "95th percentile time to converge [s]"),
               ("t_red_converge_p95_s", "95th pct. time, reduced attitude < 1 deg [s]")]  # fmt: skip
    rows = grid["cells"]

    def values(case: str, metric: str) -> np.ndarray:
        sel = [r for r in rows if r["case"] == case]
        v = np.array([r[metric] for r in sel], dtype=float)
        v[~np.isfinite(v)] = np.nan
        return v.reshape([len(axes[k]) for k in keys])

    title = (f"{grid['config']}: N = {grid['n']} per cell, |w0| <= {grid['w_max']} rad/s, horizon "
             f"{grid['horizon_s']} s (controller: nominal model; plant varied)")  # fmt: skip
    if len(keys) == 1:
        fig, axs = plt.subplots(1, len(metrics), figsize=(17, 4), constrained_layout=True)
        x = axes[keys[0]]
        for ax, (metric, label) in zip(axs, metrics, strict=True):
            for n, case in enumerate(cases):  # markers shrink case by case: equal values stay visible
                ms = max(3.0, 10.0 - 2.5 * n)
                ax.plot(x, values(case, metric), marker="o", ms=ms, label=CASE_WORDS.get(case, case))
            ax.set_xlabel(f"{keys[0]} ({KEYS[keys[0]]})")
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        axs[0].legend()
    else:
        k0, k1 = keys
        fig, axs = plt.subplots(len(cases), len(metrics), figsize=(20, 3.6 * len(cases) + 0.6),
                                constrained_layout=True, squeeze=False)  # fmt: skip
        for j, (metric, label) in enumerate(metrics):
            stack = np.stack([values(c, metric) for c in cases])
            finite = stack[np.isfinite(stack)]
            if j == 0:  # converged fraction: from 0.99 (or lower, if the data go lower) to 1, so 99.9 % shows
                lo, hi = (min(0.99, float(finite.min())) if finite.size else 0.0), 1.0
            else:
                lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
            cmap = plt.get_cmap("viridis" if j == 0 else "magma_r").with_extremes(bad="0.75")
            for i, case in enumerate(cases):
                ax = axs[i, j]
                v = stack[i]
                im = ax.imshow(v, origin="lower", aspect="auto", cmap=cmap, vmin=lo, vmax=hi)
                ax.set_xticks(range(len(axes[k1])), [f"{b:g}" for b in axes[k1]])
                ax.set_yticks(range(len(axes[k0])), [f"{a:g}" for a in axes[k0]])
                ax.set_xlabel(f"{k1} ({KEYS[k1]})")
                ax.set_ylabel(f"{k0} ({KEYS[k0]})")
                ax.set_title(f"{CASE_WORDS.get(case, case)}:\n{label}", fontsize=9)
                for (a, b), x in np.ndenumerate(v):
                    if not np.isfinite(x):
                        text = "-"
                    elif j == 0:
                        text = "100%" if x == 1.0 else f"{100 * x:.2f}%"
                    else:
                        text = f"{x:.2f}"
                    shade = 0.0 if not np.isfinite(x) else (x - lo) / (hi - lo or 1.0)
                    dark = shade < 0.5 if j == 0 else shade > 0.5
                    ax.text(b, a, text, ha="center", va="center", fontsize=7, color="w" if dark else "k")
                fig.colorbar(im, ax=ax, shrink=0.85, label=label)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
    plt.close(fig)
