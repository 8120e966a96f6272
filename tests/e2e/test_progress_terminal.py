"""Progress bars of the command-line processes on a (pseudo-)terminal: on stderr with stdout clean, never with
--json."""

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
from tests.harness.synthetic_log import write_synthetic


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


@pytest.mark.e2e  # two CLI processes on a pseudo-terminal (about 2 s)
def test_review_repair_draws_its_bar_on_a_terminal_but_not_with_json(tmp_path: Path) -> None:
    log = tmp_path / "flight.mcap"
    write_synthetic(log)
    _, err = _on_a_terminal("review", str(log), "--repair", str(tmp_path / "a.mcap"))
    assert "repair flight.mcap" in err
    out, err = _on_a_terminal("review", str(log), "--repair", str(tmp_path / "b.mcap"), "--json")
    assert "repair flight.mcap" not in err and (tmp_path / "b.mcap").exists()
    assert json.loads(out)


@pytest.mark.e2e  # two CLI processes on a pseudo-terminal (about 2 s)
def test_review_shows_the_bytes_read_on_a_terminal_and_stdout_stays_clean(tmp_path: Path) -> None:
    log = tmp_path / "flight.mcap"
    write_synthetic(log)
    out, err = _on_a_terminal("review", str(log))
    assert "review flight.mcap" in err and "100%" in err
    assert "review flight.mcap" not in out
    out, err = _on_a_terminal("review", str(log), "--json")
    assert "review flight.mcap" not in err
    assert json.loads(out)
