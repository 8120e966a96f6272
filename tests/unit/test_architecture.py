"""The layout's rules. The import rules are import-linter contracts in pyproject.toml (layers, the pure core,
sitl importing nothing from tiltlink, who may import sitl); this runs them, so a violation fails the suite. One
rule import-linter cannot express: pymavlink's process-global choices are made in one module (tiltlink.wire.mavlink)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.harness.paths import ROOT


def test_import_contracts_hold():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    if not Path(exe).exists():
        pytest.fail("lint-imports (import-linter) is not installed: pip install -e '.[dev]'")
    run = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-2000:]
    assert "0 broken" in run.stdout, run.stdout[-3000:]


def test_pymavlink_globals_are_set_in_one_place():
    setters = sorted(
        str(p.relative_to(ROOT))
        for p in [*ROOT.glob("tiltlink/**/*.py"), *ROOT.glob("sitl/**/*.py")]
        if 'environ["MAVLINK20"]' in p.read_text() or "set_dialect(" in p.read_text()
    )
    assert setters == ["tiltlink/wire/mavlink.py"]
