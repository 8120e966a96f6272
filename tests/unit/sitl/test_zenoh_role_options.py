"""The Zenoh role's options for a client that batches as PX4's does and for a stalled path: parsed, checked,
and the batch size accepted by zenoh.Config."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from sitl.autopilot.server import build_parser, main
from sitl.zenoh.session import client_config
from tests.harness.paths import ROOT


def test_the_batch_size_goes_into_the_client_config() -> None:
    c = client_config("tcp/127.0.0.1:7447", 0.2, 256)
    assert json.loads(c.get_json("transport/link/tx/batch_size")) == 256
    assert json.loads(client_config("tcp/127.0.0.1:7447", 0.2).get_json("transport/link/tx/batch_size")) == 65535


def test_the_options_parse() -> None:
    a = build_parser().parse_args(["--link", "zenoh", "--batch-size", "256", "--stall-after", "1.5"])
    assert a.batch_size == 256 and a.stall_after == 1.5
    assert build_parser().parse_args([]).batch_size is None


@pytest.mark.parametrize("size", ["16", "70000"])
def test_a_batch_size_zenoh_cannot_use_is_refused(size: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--link", "zenoh", "--batch-size", size]) != 0
    assert "--batch-size must be 64..65535" in capsys.readouterr().err


@pytest.mark.parametrize("module", ["sitl.zenoh.autopilot", "sitl.zenoh.bridge", "sitl.autopilot.server"])
def test_the_zenoh_role_imports_first_in_a_fresh_interpreter(module: str) -> None:
    """``--fault``'s names come from ``sitl.zenoh.faults``: when the server imported them from the Zenoh role,
    which imports ``sitl.autopilot``, importing ``sitl.zenoh.autopilot`` first (as test_zenoh_role.py run alone
    does) failed on the cycle."""
    done = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
