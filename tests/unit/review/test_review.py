"""`tiltlink review`: the numbers match values computed directly from a synthetic log with known content."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.harness.hand_log import (
    U_MAX,
    write_hand_log,
)
from tests.harness.synthetic_log import LATE, N, phase_of, pos_of, red_of, t_of, write_synthetic, yaw_of
from tiltlink.log.read import read_log
from tiltlink.review.report import main
from tiltlink.review.summary import summarize


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("review")
    a, b = d / "tilt.mcap", d / "conventional.mcap"
    write_synthetic(a)
    write_synthetic(b, scale=2.0)
    return a, b


@pytest.fixture(scope="module")
def hand_logs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("hand")
    a, b = d / "hand.mcap", d / "hand_x2.mcap"
    write_hand_log(a)
    write_hand_log(b, red_scale=2.0)
    return a, b


def _window() -> np.ndarray:
    return np.array([k for k in range(N) if phase_of(t_of(k)) == "scenario"])


def test_error_statistics_match_direct_computation(logs: tuple[Path, Path]) -> None:
    s = summarize(read_log(logs[0]), settle_pos_m=0.05, settle_deg=2.0)
    ks = _window()
    ts = ks / 1000.0
    red = np.array([red_of(t, 1.0) for t in ts])
    yaw = np.abs([yaw_of(t) for t in ts])
    pos = np.array([math.hypot(*pos_of(t)) for t in ts])
    err = s["errors"]
    assert err["window"] == "scenario" and err["window_s"] == [1.0, 2.999] and err["samples"] == len(ks)
    assert err["red_rms_deg"] == pytest.approx(math.sqrt(np.mean(red**2)), rel=1e-12)
    assert err["red_max_deg"] == pytest.approx(10.0)
    assert err["yaw_rms_deg"] == pytest.approx(math.sqrt(np.mean(yaw**2)), rel=1e-12)
    assert err["yaw_max_deg"] == pytest.approx(4.0)
    assert err["pos_rms_m"] == pytest.approx(math.sqrt(np.mean(pos**2)), rel=1e-12)
    assert err["red_max_all_deg"] == pytest.approx(20.0)  # takeoff is outside the window but counted here
    # settling: red = 10 exp(-(t - 1)/0.2) falls below 2 deg after 0.2 ln 5 = 0.3219 s (next 1 ms sample)
    st = s["settle"]
    assert st["red_s"] == pytest.approx(math.ceil(0.2 * math.log(5.0) * 1000) / 1000, abs=1.5e-3)
    # position: |(0.1 exp(-(t-1)), -0.02)| <= 0.05 once 0.1 exp(-s) <= sqrt(0.05^2 - 0.02^2)
    assert st["pos_s"] == pytest.approx(-math.log(math.sqrt(0.05**2 - 0.02**2) / 0.1), abs=1.5e-3)
    assert st["yaw_s"] is None  # a 4 deg oscillation never settles in a 2 deg band


def test_allocation_saturation_and_timing(logs: tuple[Path, Path]) -> None:
    s = summarize(read_log(logs[0]))
    alloc = s["allocation"]
    assert alloc["cycles"] == N
    assert alloc["tilt_limited_fraction"] == pytest.approx(0.1)
    assert alloc["thrust_limited_fraction"] == pytest.approx(0.1)
    assert alloc["yaw_limited_fraction"] == 0.0
    motors = s["saturation"]["motors"]
    assert [m["motor"] for m in motors] == [1, 2, 3, 4]
    assert motors[0]["at_max_s"] == pytest.approx(0.5, abs=1e-9) and motors[0]["at_min_s"] == 0.0
    assert motors[1]["at_min_s"] == pytest.approx(0.25, abs=1e-9) and motors[1]["at_max_s"] == 0.0
    assert motors[0]["at_max_fraction"] == pytest.approx(0.5 / 4.0, rel=1e-3)
    loop = s["loop"]
    periods = np.array([0.001 + 0.0001 * (-1) ** k for k in range(1, N)])
    assert loop["cycles"] == N and loop["late_cycles"] == len(LATE)
    assert loop["late_fraction"] == pytest.approx(len(LATE) / N)
    assert loop["period_mean_s"] == pytest.approx(periods.mean(), rel=1e-12)
    assert loop["period_jitter_s"] == pytest.approx(periods.std(), rel=1e-9)
    assert loop["period_max_s"] == pytest.approx(0.0011)
    assert loop["compute_max_s"] == pytest.approx(1e-4 + 6e-6)
    assert s["duration_s"] == pytest.approx(3.999)


def test_rates_gaps_offboard_rule_and_events(logs: tuple[Path, Path]) -> None:
    s = summarize(read_log(logs[0]))
    assert s["rates"]["/tiltlink/state"]["count"] == N
    assert s["rates"]["/tiltlink/state"]["rate_hz"] == pytest.approx(1000.0)
    att = s["mavlink"]["in"]["ATTITUDE_QUATERNION"]
    assert att["count"] == N // 10 and att["rate_hz"] == pytest.approx(100.0)
    sp = s["mavlink"]["out"]["SET_ATTITUDE_TARGET"]
    ob = s["offboard"]
    assert sp["max_gap_s"] == pytest.approx(0.8, abs=1.5e-3)
    assert ob["max_gap_s"] == sp["max_gap_s"] and ob["max_gap_at_s"] == pytest.approx(2.0, abs=1.5e-3)
    assert ob["gaps_over_0_5_s"] == 1 and ob["ok"] is False
    events = s["events"]
    assert [e["message"] for e in events] == ["connected", "armed", "failsafe: offboard lost"]
    assert [e["t"] for e in events] == pytest.approx([0.0, 0.5, 3.5])  # flight time, not log time
    assert [e["level"] for e in events] == ["INFO", "INFO", "WARN"]


def test_text_table_and_compare(hand_logs: tuple[Path, Path], capsys: pytest.CaptureFixture[str]) -> None:
    """The table shows the hand-derived numbers (formatted to 3 decimals, ms where the label says so)."""
    assert main([str(hand_logs[0]), "--compare", str(hand_logs[1])]) == 0
    text = capsys.readouterr().out
    assert "hand.mcap" in text and "hand_x2.mcap" in text

    def row(label: str) -> str:
        return next(line for line in text.splitlines() if line.startswith(label))

    # sqrt(15.725) = 3.9655; the second log has every scenario red error doubled: 7.9310 / 20
    assert row("reduced-attitude error RMS").split()[-6:] == ["3.965", "/", "10.000", "7.931", "/", "20.000"]
    assert row("yaw error RMS").split()[-6:] == ["2.449", "/", "5.000"] * 2  # sqrt(6) = 2.4495
    assert row("position error RMS").split()[-3:] == ["0.274", "/", "0.500"]  # sqrt(0.07528) = 0.2744
    assert row("loop period mean / jitter [ms]").split()[-3:] == ["100.000", "/", "9.733"]  # sqrt(.0018/19)
    assert row("late cycles").split()[2:7] == ["2", "of", "20", "(10.00", "%)"]
    assert row("setpoints sent / max gap [ms]").split()[-3:] == ["14", "/", "700.0"]
    assert row("offboard 2 Hz rule kept").split()[-2:] == ["NO", "NO"]
    assert row("tilt / thrust / yaw limited [% cycles]").split()[-5:] == ["10.0", "/", "20.0", "/", "5.0"]
    assert row("motor 1 at u_min / u_max [s]").split()[-3:] == ["0.000", "/", "0.300"]
    assert row("settle: reduced att. (2.0 deg) [s]").split()[-2:] == ["0.400", "0.400"]
    assert "failsafe: offboard lost" in text and "    1.550 s  WARN" in text
    assert main([str(hand_logs[0]), "--compare", str(hand_logs[1]), "--json"]) == 0
    both = json.loads(capsys.readouterr().out)
    assert [Path(r["file"]).name for r in both["runs"]] == ["hand.mcap", "hand_x2.mcap"]
    assert [r["errors"]["red_max_deg"] for r in both["runs"]] == [10.0, 20.0]
    assert both["runs"][1]["errors"]["red_rms_deg"] == pytest.approx(2 * math.sqrt(15.725), rel=1e-12)


def test_csv_export(logs: tuple[Path, Path], tmp_path: Path) -> None:
    assert main([str(logs[0]), "--csv", str(tmp_path / "csv")]) == 0
    files = {p.name for p in (tmp_path / "csv").iterdir()}
    assert {"tiltlink_control.csv", "tiltlink_errors.csv", "events.csv"} <= files
    assert "mavlink_out_SET_ATTITUDE_TARGET.csv" in files and "mavlink_in_ATTITUDE_QUATERNION.csv" in files
    with (tmp_path / "csv" / "tiltlink_control.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == N
    assert float(rows[1200]["u[0]"]) == U_MAX and rows[0]["tilt_limited"] == "True"
    with (tmp_path / "csv" / "mavlink_out_SET_ATTITUDE_TARGET.csv").open() as f:
        first = next(csv.DictReader(f))
    assert first["thrust"] == "0.5" and first["type_mask"] == "128"


def test_truncated_log_is_reviewed_with_a_warning(
    logs: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cut = tmp_path / "cut.mcap"
    data = logs[0].read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    assert main([str(cut)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("WARNING:") and "recovered" in text
    s = summarize(read_log(cut))
    assert s["complete"] is False and 0 < s["loop"]["cycles"] < N


def test_unreadable_log_is_bad_input_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "nope.mcap")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_plot_written(logs: tuple[Path, Path], tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    png = tmp_path / "fig.png"
    assert main([str(logs[0]), "--compare", str(logs[1]), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_plot_without_matplotlib_says_how_to_install(
    logs: tuple[Path, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    assert main([str(logs[0]), "--plot", str(tmp_path / "x.png")]) == 2
    out, err = capsys.readouterr()
    assert out == "", "checked before the review is printed"
    assert "matplotlib" in err and "pip install" in err and "tiltlink[plot]" in err
    assert not (tmp_path / "x.png").exists()


def test_repair_writes_a_complete_copy_of_what_was_recovered(logs: tuple[Path, Path], tmp_path: Path) -> None:
    from mcap.reader import make_reader

    cut = tmp_path / "cut.mcap"
    data = logs[0].read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.7)])
    fixed = tmp_path / "fixed.mcap"
    assert main([str(cut), "--json", "--repair", str(fixed)]) == 0
    a, b = read_log(cut), read_log(fixed)
    assert not a.complete and b.complete and b.warning is None
    assert a.metadata == b.metadata and a.counts() == b.counts()
    assert all(a.raw[t] == b.raw[t] for t in a.raw)  # same bytes, times and sequence numbers
    with fixed.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == a.message_count
    assert main([str(cut), "--repair", str(cut)]) == 2  # never overwrites the original


def test_percentile_is_nearest_rank_and_none_without_data() -> None:
    from tiltlink.log.stats import percentile

    assert percentile([], 99) is None
    xs = [float(x) for x in range(1, 101)]  # 1..100: the p-th percentile is p itself
    assert [percentile(xs, p) for p in (0, 1, 50, 99, 99.5, 100)] == [1.0, 1.0, 50.0, 99.0, 100.0, 100.0]
    assert percentile([4.0, 1.0, 3.0, 2.0], 50) == 2.0  # unsorted input; the lower middle (never interpolated)
    assert percentile([4.0, 1.0, 3.0, 2.0], 51) == 3.0
    rng = np.random.default_rng(3)
    for n in (1, 2, 7, 1000):
        v = rng.normal(size=n).tolist()
        s = sorted(v)
        for p in (50, 90, 99):  # the definition review used before: s[ceil(p/100 n) - 1]
            assert percentile(v, p) == s[min(n - 1, max(0, math.ceil(p / 100 * n) - 1))]
