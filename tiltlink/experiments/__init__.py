"""``tiltlink experiment NAME``: the paper's experiments (Fig. 4-12) and a convergence sweep, with claims as numbers.

Command line (``tiltlink.app.experiment``):
``tiltlink experiment {reorient,recovery,flip,sweep} [--through mavlink] [--plot PNG] [--json] [--quick]``.
The closed loop runs in one process (core + SITL dynamics, 1 kHz, Table I vehicle); ``--through mavlink`` flies
``recovery`` and ``flip`` through the bridge against ``python -m sitl sim`` in lockstep instead (reorient and sweep
are in-process only, see their modules). Each run records one MCAP
per case (``--record DIR``, default ``logs/experiments``; ``--no-record`` to skip), prints a table of claims with
the measured value and PASS/FAIL (or, with ``--json``, ``{"cases": {CASE: {METRIC: value}}, "claims": [...]}``),
and exits 0 only when every claim passes.

Public API: :func:`run_experiment` (returns a :class:`~tiltlink.experiments.common.Result`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from tiltlink.experiments.common import Result

__all__ = ["EXPERIMENTS", "Result", "run_experiment"]

EXPERIMENTS = ("reorient", "recovery", "flip", "sweep")


def _runner(name: str) -> Callable[..., Result]:
    from tiltlink.experiments import flip, recovery, reorient, sweep

    return {"reorient": reorient.run, "recovery": recovery.run, "flip": flip.run, "sweep": sweep.run}[name]


def run_experiment(name: str, quick: bool = False, **options: Any) -> Result:
    """Run experiment ``name`` (one of :data:`EXPERIMENTS`) in-process; ``quick`` is the reduced test form."""
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}: choose one of {', '.join(EXPERIMENTS)}")
    return _runner(name)(quick=quick, **options)
