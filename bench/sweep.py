"""How fast the convergence sweep's closed loop runs: ``python -m bench.sweep [--n N] [--full]``.

Prints one JSON object, every figure measured in this one run on the same initial conditions (tilt-prioritized
law (21) with the prioritized allocation (41)-(47), RK4 of (11)-(12) at 1 kHz, the 1° convergence tests):

* ``numpy_vehicle_steps_per_s``: the NumPy batch path (``sweep.simulate_numpy``, what the kernel is checked against);
* ``fast_vehicle_steps_per_s``: the compiled kernel over all cores (``kernel.run_parallel``, the sweep's path),
  ``fast_serial_vehicle_steps_per_s`` on one core (``kernel.run_serial``, a Dask task's path);
* ``scalar_vehicle_steps_per_s``: one vehicle at a time, ``Controller.step`` (law + allocation) and the SITL's
  ``Vehicle.advance`` (RK4 of (10)-(12)), the path a single flight takes;
* ``speedup`` = fast / numpy (target: >= 10 on a 2-core machine), ``speedup_one_core`` = the serial
  kernel / numpy (both on one core), ``speedup_vs_scalar``;
* ``compile_s``: the kernel's first call in a fresh process with an empty numba cache (both variants), and
  ``cache_load_s`` the same with the cache written (what every later process pays);
* ``load_avg``: the machine's 1-minute load before and after (the machine is shared: ratios measured in one run
  are the figures to compare).

``--full`` adds the wall time of the whole ``tiltlink experiment sweep`` computation (N = 10 000, 4 cases, 10 s):
in-process, and on a local Dask cluster of 2 workers (``dask_overhead_s``: the difference, cluster start
included). Each rate is the best of ``--rounds`` rounds, the paths taking turns.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sitl.config import load_vehicle
from sitl.dynamics import State, Vehicle
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions, VehicleState
from tiltlink.control.reference import Reference
from tiltlink.experiments import montecarlo, sweep

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "hummingbird.toml"
ROOT = Path(__file__).resolve().parents[1]

_COMPILE = """
import time, numpy as np
t0 = time.perf_counter()
from tiltlink.experiments import montecarlo, sweep
from tiltlink.control.config import load_config
t1 = time.perf_counter()
cfg = load_config({config!r})
q0, w0 = sweep.initial_conditions(4, 0, 10.0)
m = montecarlo.make_model(cfg, 0.002, 1e-3, 1.0)
c = montecarlo.Case("tilt", True)
t2 = time.perf_counter()
montecarlo.run_chunk(m, c, q0, w0, parallel=False)
t3 = time.perf_counter()
montecarlo.run_chunk(m, c, q0, w0, parallel=True)
t4 = time.perf_counter()
print(t3 - t2 + t4 - t3, t1 - t0)
"""


def first_call(cache_dir: str) -> float:
    """Seconds for the first call of both kernel variants in a fresh process using numba cache ``cache_dir``."""
    env = dict(
        os.environ, NUMBA_CACHE_DIR=cache_dir, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")
    )
    out = subprocess.run([sys.executable, "-c", _COMPILE.format(config=str(CONFIG))], env=env, check=True,
                         capture_output=True, text=True, cwd=ROOT).stdout  # fmt: skip
    return float(out.split()[0])


def best(fn, rounds: int) -> float:  # type: ignore[no-untyped-def]
    """Shortest of ``rounds`` timed calls [s]."""
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def scalar_rate(cfg, params, q0: np.ndarray, w0: np.ndarray, steps: int) -> float:  # type: ignore[no-untyped-def]
    """Vehicle-steps/s of Controller.step + Vehicle.advance, one vehicle after the other."""
    ctl = Controller(cfg, ControllerOptions(law="tilt", allocation="prioritized"))
    ref = Reference(p=(0.0, 0.0, 100.0), q_d=(1.0, 0.0, 0.0, 0.0), f=cfg.hover_thrust)
    hover = [cfg.hover_thrust / 4.0] * 4
    dt = 1e-3
    vehicles = [Vehicle(params, State(p=np.array([0.0, 0.0, 100.0]), q=q, w=w, u=np.array(hover))) for q, w in
                zip(q0, w0, strict=True)]  # fmt: skip

    def loop() -> None:
        for veh in vehicles:
            step, adv = ctl.step, veh.advance
            for _ in range(steps):
                s = veh.values
                out = step(VehicleState(veh.t, s[0:3], s[3:6], s[6:10], s[10:13]), ref)
                adv(out.u, dt)

    return len(vehicles) * steps / best(loop, 3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=10_000, help="vehicles for the batch paths (default 10000)")
    ap.add_argument("--rounds", type=int, default=4, help="timed rounds per path, alternating (default 4)")
    ap.add_argument("--full", action="store_true", help="also time the whole 10 000-run sweep in-process and on Dask")
    args = ap.parse_args(argv)
    load_before = os.getloadavg()[0]
    cfg = load_config(CONFIG)
    params = load_vehicle(CONFIG)
    q0, w0 = sweep.initial_conditions(args.n, 0, 10.0)

    with tempfile.TemporaryDirectory() as cache:
        compile_s = first_call(cache)
        cache_load_s = first_call(cache)

    numpy_steps, fast_steps = 200, 1000
    model = montecarlo.make_model(cfg, fast_steps * 1e-3, 1e-3, sweep.TOL_DEG)
    case = montecarlo.Case("tilt", True)
    montecarlo.run_chunk(model, case, q0[:4], w0[:4], parallel=False)  # both variants loaded before timing
    montecarlo.run_chunk(model, case, q0[:4], w0[:4], parallel=True)
    times: dict[str, list[float]] = {"numpy": [], "fast": [], "serial": []}
    for _ in range(args.rounds):  # alternate the paths, so that they share whatever else the machine is doing
        times["numpy"].append(best(lambda: sweep.simulate_numpy("tilt", True, q0, w0, cfg, numpy_steps * 1e-3), 1))
        times["fast"].append(best(lambda: montecarlo.run_chunk(model, case, q0, w0, parallel=True), 1))
        times["serial"].append(best(lambda: montecarlo.run_chunk(model, case, q0, w0, parallel=False), 1))
    t_np, t_fast, t_serial = (min(times[k]) for k in ("numpy", "fast", "serial"))
    # the two paths agree on these runs (bit for bit; tests/unit/experiments/test_sweep_kernel.py checks it on every
    # case and plant)
    m_short = montecarlo.make_model(cfg, numpy_steps * 1e-3, 1e-3, sweep.TOL_DEG)
    ref = sweep.simulate_numpy("tilt", True, q0[:500], w0[:500], cfg, numpy_steps * 1e-3)
    got = sweep.summarize(montecarlo.run_chunk(m_short, case, q0[:500], w0[:500], parallel=True))
    assert all(np.array_equal(ref[k], got[k]) for k in ref), "kernel and NumPy path differ"
    scalar = scalar_rate(cfg, params, q0[:20], w0[:20], 500)

    numpy_rate = args.n * numpy_steps / t_np
    fast_rate = args.n * fast_steps / t_fast
    result: dict[str, object] = {
        "numpy_vehicle_steps_per_s": round(numpy_rate),
        "fast_vehicle_steps_per_s": round(fast_rate),
        "fast_serial_vehicle_steps_per_s": round(args.n * fast_steps / t_serial),
        "scalar_vehicle_steps_per_s": round(scalar),
        "speedup": round(fast_rate / numpy_rate, 1),
        "speedup_one_core": round(args.n * fast_steps / t_serial / numpy_rate, 1),
        "speedup_vs_scalar": round(fast_rate / scalar, 1),
        "compile_s": round(compile_s, 2),
        "cache_load_s": round(cache_load_s, 2),
        "n": args.n,
        "threads": __import__("numba").get_num_threads(),
        "cpus": os.cpu_count(),
    }
    if args.full:
        model = montecarlo.make_model(cfg, 10.0, 1e-3, sweep.TOL_DEG)
        cases = {k: montecarlo.Case(law, sat) for k, (law, sat) in sweep.CASES.items()}
        q, w = sweep.initial_conditions(10_000, 0, 10.0)
        t0 = time.perf_counter()
        a = montecarlo.run_cases(model, cases, q, w)
        t1 = time.perf_counter()
        b = montecarlo.run_cases(model, cases, q, w, workers=2)
        t2 = time.perf_counter()
        assert all(np.array_equal(getattr(a[k], f), getattr(b[k], f)) for k in a for f in montecarlo.Raw._fields)
        result.update(sweep_in_process_s=round(t1 - t0, 1), sweep_dask_2_workers_s=round(t2 - t1, 1),
                      dask_overhead_s=round(t2 - t1 - (t1 - t0), 1))  # fmt: skip
    result["load_avg"] = [round(load_before, 2), round(os.getloadavg()[0], 2)]
    print(json.dumps(result))
    return 0 if math.isfinite(fast_rate) else 1


if __name__ == "__main__":
    sys.exit(main())
