"""Progress on a terminal, silence elsewhere: long work (experiments, the sweep in-process and on Dask, log
repair) draws a tqdm bar on stderr only when stderr is a terminal, never with -q / --json, never on stdout."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest

from tests.harness.paths import ROOT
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


def _on_a_terminal(*args: str) -> tuple[str, str]:
    """Run ``tiltlink ARGS`` with stderr on a pseudo-terminal (80 columns) and stdout on a pipe."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 80, 0, 0))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "tiltlink.app.cli", *args], stdout=subprocess.PIPE, stderr=slave,
                            env=env, cwd=ROOT)  # fmt: skip
    os.close(slave)
    err = b""
    try:
        while chunk := os.read(master, 4096):
            err += chunk
    except OSError:  # EIO: the child closed the terminal
        pass
    finally:
        os.close(master)
        assert proc.stdout is not None
        out = proc.stdout.read()
        proc.wait(timeout=60)
    return out.decode(), err.decode(errors="replace")


@pytest.mark.e2e  # three CLI processes (about 5 s); the in-process tests above cover the rule itself
def test_a_terminal_gets_the_bar_on_stderr_and_stdout_stays_clean() -> None:
    out, err = _on_a_terminal("experiment", "recovery", "--quick", "--no-record")
    assert "recovery (process)" in err and "4/4" in err
    assert "claims pass" in out and "case/s" not in out
    out, err = _on_a_terminal("experiment", "recovery", "--quick", "--no-record", "--json")
    assert "case/s" not in err
    assert json.loads(out)["cases"]["a"]
    _, err = _on_a_terminal("experiment", "recovery", "--quick", "--no-record", "-q")
    assert "case/s" not in err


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


@pytest.mark.e2e  # two CLI processes on a pseudo-terminal (about 2 s)
def test_review_repair_draws_its_bar_on_a_terminal_but_not_with_json(tmp_path: Path) -> None:
    from tests.test_review import write_synthetic

    log = tmp_path / "flight.mcap"
    write_synthetic(log)
    _, err = _on_a_terminal("review", str(log), "--repair", str(tmp_path / "a.mcap"))
    assert "repair flight.mcap" in err
    out, err = _on_a_terminal("review", str(log), "--repair", str(tmp_path / "b.mcap"), "--json")
    assert "repair flight.mcap" not in err and (tmp_path / "b.mcap").exists()
    assert json.loads(out)


@pytest.mark.e2e  # two CLI processes on a pseudo-terminal (about 2 s)
def test_review_shows_the_bytes_read_on_a_terminal_and_stdout_stays_clean(tmp_path: Path) -> None:
    from tests.test_review import write_synthetic

    log = tmp_path / "flight.mcap"
    write_synthetic(log)
    out, err = _on_a_terminal("review", str(log))
    assert "review flight.mcap" in err and "100%" in err
    assert "review flight.mcap" not in out
    out, err = _on_a_terminal("review", str(log), "--json")
    assert "review flight.mcap" not in err
    assert json.loads(out)
