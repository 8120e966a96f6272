"""What runs write under logs/ never shows up as untracked: git keeps only logs/.gitkeep there."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]  # the repository (this file: tests/<tier>/)


def _ignored(path: str) -> bool:
    r = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "-q", "--no-index", path], check=False)
    return r.returncode == 0


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
@pytest.mark.parametrize(
    "path",
    ["logs/hover-20260101-120000.mcap", "logs/hover-20260101-120000-px4-params.json", "logs/experiments/a.mcap"],
)
def test_what_runs_write_under_logs_is_ignored(path: str) -> None:
    assert _ignored(path)


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
def test_logs_gitkeep_is_not_ignored() -> None:
    assert not _ignored("logs/.gitkeep")
