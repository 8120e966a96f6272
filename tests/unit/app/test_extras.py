"""The optional extras: without ``[sweep]`` the sweep takes the NumPy path (the same numbers) and says so once; a
command whose extra is missing says in one line which one to install and exits 2. Missing packages are simulated
by ``sys.modules[name] = None`` (``import name`` then raises ImportError, ``find_spec`` finds nothing)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from tiltlink.app.cli import main
from tiltlink.experiments import montecarlo
from tiltlink.experiments.common import load
from tiltlink.experiments.montecarlo import NO_NUMBA, Case, Plant, make_model, run_cases
from tiltlink.experiments.sweep import initial_conditions
from tiltlink.extras import EXTRAS, installed_extras, missing_extra

CASES = {
    "tilt_sat_lag": Case("tilt", True, Plant(rotor_lag=0.02)),
    "conventional": Case("conventional", False, Plant(inertia=(1.2, 0.9, 1.1))),
}


def test_without_numba_the_sweep_gives_the_kernel_s_numbers_and_says_so_once(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("numba")
    cfg, _ = load()
    model = make_model(cfg, horizon=0.3, dt=1e-3, tol_deg=1.0)
    q0, w0 = initial_conditions(24, seed=3, w_max=10.0)
    compiled = run_cases(model, CASES, q0, w0, chunk=10, progress=False)
    assert NO_NUMBA not in capsys.readouterr().err
    monkeypatch.setattr(montecarlo, "kernel", None)
    assert not montecarlo.compiled()
    fallback = run_cases(model, CASES, q0, w0, chunk=10, progress=False)
    assert capsys.readouterr().err.count(NO_NUMBA) == 1
    for name in CASES:
        for a, b in zip(compiled[name], fallback[name]):
            np.testing.assert_array_equal(a, b)
    assert not np.array_equal(compiled["tilt_sat_lag"].q, q0), "the runs moved"


def test_version_says_which_extras_are_missing(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "numba", None)
    monkeypatch.setitem(sys.modules, "foxglove", None)
    assert installed_extras() == [e for e in EXTRAS if e not in ("sweep", "live")]
    with pytest.raises(SystemExit):
        main(["--version"])
    assert "not installed: sweep, live" in capsys.readouterr().out


@pytest.mark.parametrize("command", [["demo", "--live"], ["run", "--live", "9000", "--no-record"]])
def test_live_without_foxglove_names_the_extra_before_anything_starts(
    command: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)
    assert main(command) == 2
    err = capsys.readouterr().err
    assert err == "tiltlink: error: --live needs the 'live' extra: pip install 'tiltlink[live]'\n"


def test_experiment_plot_without_matplotlib_exits_2_before_running(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert main(["experiment", "recovery", "--plot", str(tmp_path / "f.png")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err == "tiltlink experiment: --plot needs the 'plot' extra: pip install 'tiltlink[plot]'\n"


def test_a_dask_sweep_without_distributed_names_the_extra(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["experiment", "sweep", "--quick", "--workers", "2", "--no-record"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tiltlink experiment: --scheduler / --workers needs the 'sweep' extra")
    assert err[0].endswith("pip install 'tiltlink[sweep]'")


def test_missing_extra_is_one_line_with_the_cause() -> None:
    msg = str(missing_extra("plot", "--plot", ImportError("No module named 'matplotlib'")))
    assert msg == "--plot needs the 'plot' extra (No module named 'matplotlib'): pip install 'tiltlink[plot]'"
