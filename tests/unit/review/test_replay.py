"""`tiltlink replay`: a recorded flight reproduces bit for bit; an altered gain or law is caught."""

from __future__ import annotations

from pathlib import Path

import pytest

from tiltlink.log.recorder import Recorder
from tiltlink.review.replay import main


def test_log_without_config_cannot_be_replayed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bare.mcap"
    with Recorder(path, {"scenario": "x"}):
        pass
    assert main([str(path)]) == 2
    assert "config" in capsys.readouterr().err
