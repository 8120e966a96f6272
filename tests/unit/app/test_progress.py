"""Progress on a terminal, silence elsewhere: long work (experiments, the sweep in-process and on Dask, log
repair) draws a tqdm bar on stderr only when stderr is a terminal, never with -q / --json, never on stdout."""

from __future__ import annotations

from pathlib import Path

import pytest

from tiltlink.app.experiment import main
from tiltlink.experiments import run_experiment
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.export import repair
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.progress import bar

SWEEP = {"n": 8, "horizon": 0.05}  # 4 cases x 1 chunk of 8 runs, 50 steps each


def test_the_bar_follows_the_rule(capsys: pytest.CaptureFixture[str]) -> None:
    for enabled, shown in ((None, False), (False, False), (True, True)):  # capsys' stderr is not a terminal
        with bar(3, "work", enabled) as b:
            b.update(3)
        out, err = capsys.readouterr()
        assert out == ""
        assert ("work" in err and "3/3" in err) is shown, (enabled, err)


def test_experiment_cli_is_quiet_when_stderr_is_not_a_terminal(capsys: pytest.CaptureFixture[str]) -> None:
    main(["recovery", "--quick", "--no-record"])
    out, err = capsys.readouterr()
    assert "claims pass" in out
    assert err == ""


def test_forced_bars_name_the_work_and_count_it(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    run_experiment("recovery", quick=True, progress=True)
    err = capsys.readouterr().err
    assert "recovery (process)" in err and "4/4" in err and "a_clip" in err  # cases, named as they run
    path = tmp_path / "run.mcap"
    with Recorder(path, demo_metadata()) as rec:
        demo_flight(rec, cycles=200)
    log = read_log(path)
    repair(log, tmp_path / "fixed.mcap", progress=True)
    err = capsys.readouterr().err
    assert f"repair {path.name}" in err and "100%" in err and "msg" in err
    repair(log, tmp_path / "fixed2.mcap")  # default: stderr is not a terminal here
    assert capsys.readouterr().err == ""


def test_the_sweep_bar_counts_chunks_in_process(capsys: pytest.CaptureFixture[str]) -> None:
    run_experiment("sweep", quick=True, progress=True, **SWEEP)
    out, err = capsys.readouterr()
    assert out == ""
    assert "sweep" in err and "4/4" in err and "conventional_sat" in err
    run_experiment("sweep", quick=True, **SWEEP)  # None: not a terminal
    assert capsys.readouterr().err == ""


def test_replay_counts_cycles_when_asked_and_is_quiet_otherwise(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from tiltlink.review.replay import main as replay_main
    from tiltlink.review.replay import replay

    path = tmp_path / "run.mcap"
    with Recorder(path, demo_metadata()) as rec:
        demo_flight(rec, cycles=300)
    result = replay(read_log(path), progress=True)
    err = capsys.readouterr().err
    assert result.ok and f"replay {path.name}" in err and "300/300" in err
    assert replay_main([str(path)]) == 0
    out, err = capsys.readouterr()
    assert "reproduced bit for bit" in out and "cycle/s" not in err  # not a terminal
