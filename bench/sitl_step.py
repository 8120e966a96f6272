"""How fast the SITL vehicle model steps: ``python -m bench.sitl_step [--config FILE] [--n N] [--seconds S]``.

Prints one JSON line: ``steps_per_s`` (single vehicle, ``Vehicle.step`` = one 1 kHz RK4 substep plus the
returned State snapshot), ``advance_steps_per_s`` (the same without the snapshot), and
``batch_vehicle_steps_per_s`` (``VehicleBatch.advance`` over N vehicles, vehicles x steps per second). Each
figure is the best of several short timed rounds (the machine is shared: the best round is the one
least disturbed by other processes). Targets: >= 50 000 and >= 2 000 000.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sitl.batch import BatchState, VehicleBatch
from sitl.config import load_vehicle
from sitl.dynamics import State, Vehicle

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "sih_quadx.toml"


def best_rate(run: Callable[[int], None], count: int, rounds: int) -> float:
    """Best ``count / seconds`` over ``rounds`` timed calls of ``run(count)`` (after one warm-up)."""
    run(max(1, count // 10))
    best = 0.0
    for _ in range(rounds):
        t0 = time.perf_counter()
        run(count)
        best = max(best, count / (time.perf_counter() - t0))
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.sitl_step", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=str(DEFAULT_CONFIG), help="vehicle file (default: the SIH quad-x)")
    ap.add_argument("--n", type=int, default=10000, help="vehicles in the batch (default 10000)")
    ap.add_argument("--rounds", type=int, default=15, help="timed rounds per figure (default 15)")
    args = ap.parse_args(argv)
    p = load_vehicle(args.config)
    dt = 1.0 / p.sim.physics_rate_hz
    hover = [1.001 * p.mass * p.gravity / p.n_rotors] * p.n_rotors  # slightly above: climbing, not landed

    veh = Vehicle(p, State(p=np.array([0.0, 0.0, 10.0]), u=np.array(hover)))

    def single(k: int) -> None:
        step = veh.step
        for _ in range(k):
            step(hover, dt)

    def single_advance(k: int) -> None:
        adv = veh.advance
        for _ in range(k):
            adv(hover, dt)

    batch = VehicleBatch(p, args.n, state=BatchState.hover_at(args.n, p.n_rotors, 10.0))
    u = np.tile(hover, (args.n, 1))

    def batched(k: int) -> None:
        for _ in range(k):
            batch.advance(u, dt)

    result = {
        "steps_per_s": round(best_rate(single, 5000, args.rounds)),
        "advance_steps_per_s": round(best_rate(single_advance, 5000, args.rounds)),
        "batch_vehicle_steps_per_s": round(best_rate(batched, 10, args.rounds) * args.n),
        "batch_n": args.n,
        "config": Path(args.config).name,
        "physics_rate_hz": p.sim.physics_rate_hz,
    }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
