"""The sweep on Dask (local clusters of worker processes): the same numbers as in-process for any worker count and
chunk size, a worker killed mid-sweep changes nothing, an unreachable scheduler is one clear error."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from tiltlink.app.experiment import main
from tiltlink.control.config import load_config
from tiltlink.experiments import montecarlo, sweep
from tiltlink.experiments.montecarlo import Case, Plant

pytestmark = pytest.mark.e2e

CFG = load_config("configs/hummingbird.toml")
CASES = {
    "proposed_sat": Case("tilt", True),
    "conventional": Case("conventional", False),
    "proposed_lag": Case("tilt", True, Plant(inertia=(1.2, 1.2, 1.2), rotor_lag=0.02)),
}


def _same(a: dict[str, montecarlo.Raw], b: dict[str, montecarlo.Raw]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        for field in montecarlo.Raw._fields:
            np.testing.assert_array_equal(getattr(a[name], field), getattr(b[name], field), err_msg=(name, field))


def _reference(model: montecarlo.Model, q0: np.ndarray, w0: np.ndarray) -> dict[str, montecarlo.Raw]:
    montecarlo.run_chunk(model, CASES["proposed_sat"], q0[:2], w0[:2], parallel=False)  # the workers' kernel cached
    return montecarlo.run_cases(model, CASES, q0, w0)


def test_one_worker_two_workers_and_in_process_give_the_same_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    q0, w0 = sweep.initial_conditions(90, 3, 10.0)
    model = montecarlo.make_model(CFG, 1.5, 1e-3, sweep.TOL_DEG)
    ref = _reference(model, q0, w0)
    _same(montecarlo.run_cases(model, CASES, q0, w0, chunk=7, workers=1), ref)
    assert "sweep (Dask)" not in capsys.readouterr().err  # stderr is not a terminal: no bar
    _same(montecarlo.run_cases(model, CASES, q0, w0, chunk=20, workers=2, progress=True), ref)
    out, err = capsys.readouterr()
    assert "sweep (Dask)" in err and "15/15" in err and "sweep (Dask)" not in out  # 3 cases x 5 chunks, on stderr


def test_the_cli_on_a_local_cluster_prints_the_in_process_json(capsys) -> None:
    args = ["sweep", "-n", "60", "--horizon", "4", "--json"]
    assert main(args) == 0
    local = capsys.readouterr().out
    assert main([*args, "--workers", "2", "--chunk", "25"]) == 0
    assert capsys.readouterr().out == local


def test_a_worker_killed_mid_sweep_changes_nothing() -> None:
    from distributed import Client, LocalCluster, wait

    q0, w0 = sweep.initial_conditions(1600, 4, 10.0)
    model = montecarlo.make_model(CFG, 4.0, 1e-3, sweep.TOL_DEG)
    ref = _reference(model, q0, w0)
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        pending = montecarlo.submit(client, model, CASES, q0, w0, chunk=100)  # 48 tasks of ~0.05 s
        deadline = time.monotonic() + 60
        while not any(f.done() for f in pending.futures):
            assert time.monotonic() < deadline, "no task finished"
            time.sleep(0.01)
        busy = {addr: keys for addr, keys in client.processing().items() if keys}
        pids = client.run(os.getpid)
        victim = next(iter(busy))
        os.kill(pids[victim], signal.SIGKILL)
        done_at_kill = sum(f.done() for f in pending.futures)
        assert done_at_kill < len(pending.futures)  # it really was mid-sweep
        wait(pending.futures, timeout=120)  # no hang: Dask reruns the lost tasks
        got = montecarlo.collect(client, pending)
        assert pids[victim] not in client.run(os.getpid).values()  # that process is gone (the nanny restarted one)
    _same(got, ref)


def test_an_unreachable_scheduler_is_one_clear_error(capsys) -> None:
    t0 = time.monotonic()
    assert main(["sweep", "-n", "4", "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1"]) == 2
    err = capsys.readouterr().err
    assert err.strip().count("\n") == 0, err
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:1" in err
    assert time.monotonic() - t0 < 30
