"""`tiltlink review`'s hold numbers on a synthetic log: the steady-state error over the hold's last part, and a
still vehicle whose estimator reports a speed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tiltlink.log.recorder import Recorder
from tiltlink.review.hold import TAIL_S
from tiltlink.review.report import main
from tiltlink.review.summary import summarize

EPOCH_NS = 1_700_000_000_000_000_000
RATE = 50  # [Hz]


def write_step_log(path: Path, reported_v: float, drift: float) -> None:
    """A 2 m x step at t = 1 s flown until t = 10 s: the estimate reaches x = 1.66 m (0.34 m short) by t = 3 s and
    its position then moves at ``drift`` [m/s] while it reports ``reported_v`` [m/s] along x."""
    with Recorder(path, {"scenario": "step", "law": "tilt"}) as rec:
        for k in range(10 * RATE + 1):
            t, t_ns = k / RATE, EPOCH_NS + k * (1_000_000_000 // RATE)
            ref_x = 0.0 if t < 1.0 else 2.0
            if t < 1.0:
                x, v = 0.0, 0.0
            elif t < 3.0:
                x, v = 1.66 * (t - 1.0) / 2.0, 0.83
            else:
                x, v = 1.66 + drift * (t - 3.0), reported_v
            p, ref = [x, 0.01, 1.0], [ref_x, 0.0, 1.0]
            rec.log("/tiltlink/state", t_ns, {"t": t, "p": p, "v": [v, 0.0, 0.0], "q": [1, 0, 0, 0], "w": [0, 0, 0]})
            rec.log("/tiltlink/reference", t_ns, {"t": t, "phase": "scenario", "p": ref, "v": [0, 0, 0],
                    "a": [0, 0, 0], "yaw": 0.0, "q_d": [1, 0, 0, 0], "w_d": [0, 0, 0], "dw_d": [0, 0, 0]})  # fmt: skip
            e = [ref[i] - p[i] for i in range(3)]
            rec.log("/tiltlink/errors", t_ns, {"t": t, "red_deg": 0.0, "yaw_deg": 0.0, "pos": e,
                    "pos_norm": sum(x * x for x in e) ** 0.5})  # fmt: skip


def test_a_still_vehicle_that_reports_speed(tmp_path: Path) -> None:
    path = tmp_path / "biased.mcap"
    write_step_log(path, reported_v=0.22, drift=0.0)
    h = summarize(path)["hold"]
    assert h["hold_s"] == pytest.approx(9.0)
    assert h["window_s"][1] - h["window_s"][0] == pytest.approx(TAIL_S, abs=0.05)
    assert h["pos_error_mean_xyz_m"] == pytest.approx([0.34, -0.01, 0.0], abs=1e-9)
    assert h["pos_error_mean_m"] == pytest.approx((0.34**2 + 0.01**2) ** 0.5)
    assert h["velocity_mean_m_s"] == pytest.approx(0.22)
    assert h["position_rate_m_s"] == pytest.approx(0.0, abs=1e-12)
    assert h["still_but_reports_speed"] is True


def test_a_vehicle_that_moves_as_it_reports_is_consistent(tmp_path: Path) -> None:
    path = tmp_path / "drifting.mcap"
    write_step_log(path, reported_v=0.02, drift=0.02)
    h = summarize(path)["hold"]
    assert h["velocity_mean_m_s"] == pytest.approx(0.02)
    assert h["position_rate_m_s"] == pytest.approx(0.02, rel=1e-6)
    assert h["still_but_reports_speed"] is False
    assert h["pos_error_mean_xyz_m"][0] == pytest.approx(0.34 - 0.02 * (10.0 - TAIL_S / 2 - 3.0), abs=2e-3)


def test_the_table_has_the_line_and_json_the_numbers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "biased.mcap"
    write_step_log(path, reported_v=0.22, drift=0.0)
    assert main([str(path)]) == 0
    text = capsys.readouterr().out
    assert "hold: steady-state error [m]" in text and "0.340" in text
    assert "STILL BUT REPORTS SPEED" in text
    assert main([str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["hold"]["still_but_reports_speed"] is True
