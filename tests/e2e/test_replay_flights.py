"""`tiltlink replay` of recorded flights: a flight reproduces bit for bit (also with an inferred attitude
reference and from a truncated log); an altered gain, or a state that does not follow from the frames, is caught
at the first differing cycle."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tiltlink.experiments.common import DEFAULT_CONFIG as CONFIG
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.recorder import Recorder
from tiltlink.review.replay import main

CYCLES = 2300  # takeoff 1.5 s + settle 0.5 s, then 0.3 s of the scenario


def _record(path: Path, scenario: str, exact: bool, frames_after_cycle: bool = False) -> Path:
    with Recorder(path, demo_metadata(scenario)) as rec:
        demo_flight(rec, cycles=CYCLES, scenario=scenario, exact_reference=exact, frames_after_cycle=frames_after_cycle)
    return path


@pytest.fixture(scope="module")
def step_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _record(tmp_path_factory.mktemp("replay") / "step.mcap", "step", exact=True)


@pytest.fixture(scope="module")
def reorient_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # without the optional reference fields: replay has to infer the attitude-level reference
    return _record(
        tmp_path_factory.mktemp("replay") / "reorient.mcap", "reorient", exact=False, frames_after_cycle=True
    )


@pytest.mark.e2e
def test_recorded_flight_reproduces_bit_for_bit(step_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(step_log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] and out["cycles"] == out["matched"] == CYCLES
    assert out["reference_mode"] == {"exact": CYCLES}
    assert out["telemetry_checked"] == CYCLES and out["telemetry_mismatch"] is None  # states follow from frames


@pytest.mark.e2e
def test_inferred_attitude_reference_reproduces(reorient_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(reorient_log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] and out["matched"] == CYCLES
    assert out["reference_mode"].get("attitude", 0) > 0  # the reorientation is attitude-level
    assert out["telemetry_checked"] == CYCLES  # frames logged after their cycle, as the bridge does


@pytest.mark.e2e
def test_altered_gain_is_detected_at_the_first_differing_cycle(
    step_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = CONFIG.read_text()
    assert "kp_xy = 3.286" in text
    altered = tmp_path / "altered.toml"
    altered.write_text(text.replace("kp_xy = 3.286", "kp_xy = 3.2861"))
    assert main([str(step_log), "--config", str(altered), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert not out["ok"] and 0 < out["matched"] < CYCLES
    mm = out["mismatch"]
    assert mm["cycle"] == out["matched"] and mm["field"] == "v_des"
    assert mm["recorded"] != mm["replayed"] and mm["recorded"][0] == mm["replayed"][0]  # thrust unchanged
    assert main([str(step_log), "--config", str(CONFIG)]) == 0  # the unaltered file still reproduces
    capsys.readouterr()
    assert main([str(step_log), "--law", "conventional"]) == 1
    assert "first difference" in capsys.readouterr().out


@pytest.mark.e2e
def test_truncated_log_replays_what_was_recovered(
    step_log: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut.mcap"
    data = step_log.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    assert main([str(cut), "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["ok"] and 0 < out["cycles"] < CYCLES and out["complete_log"] is False
    assert "recovered" in captured.err


@pytest.mark.e2e
def test_state_not_following_from_the_frames_is_detected(step_log: Path) -> None:
    from tiltlink.log.read import read_log
    from tiltlink.review.replay import check_telemetry

    log = read_log(step_log)
    assert check_telemetry(log) == (CYCLES, None)
    log.messages("/tiltlink/state")[1234]["v"][1] += 1e-12  # a state the recorded telemetry does not give
    compared, mismatch = check_telemetry(log)
    assert compared == 1234 and mismatch is not None
    assert mismatch.cycle == 1234 and mismatch.field.startswith("state.v")
