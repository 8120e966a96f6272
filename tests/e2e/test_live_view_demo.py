"""``tiltlink demo --live``: the live view serves while the demo flies (a Foxglove-protocol client connected)
and the flight is recorded. At 250 Hz: the server and the recording do not depend on the rate, and the default
1 kHz demo (about 20 s; 3 s at 250 Hz) is flown by tests/e2e/test_cli.py."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.harness.paths import ROOT
from tiltlink.log.read import read_log


def _tiltlink(*args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "tiltlink.app.cli", *args]
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.e2e
def test_demo_live_serves_while_flying_and_records(tmp_path: Path) -> None:
    log = tmp_path / "demo.mcap"
    r = _tiltlink("demo", "--live", "0", "--record", str(log), "-q", "--rate", "250")  # the live view, not 1 kHz
    assert r.returncode == 0, r.stderr
    assert re.search(r"live view on ws://127\.0\.0\.1:\d+", r.stderr), r.stderr
    assert read_log(log).complete
    r = _tiltlink("demo", "--live", "--no-record")
    assert r.returncode == 2 and "--live serves the recording's channels" in r.stderr
