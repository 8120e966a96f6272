"""`tiltlink review` of a small log whose every reviewed number is worked out by hand: the review gives exactly
those numbers, and the settle bands given on the command line apply."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tests.harness.hand_log import (
    HN,
    write_hand_log,
)
from tiltlink.log.read import read_log
from tiltlink.review.report import main
from tiltlink.review.summary import summarize


@pytest.fixture(scope="module")
def hand_logs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("hand")
    a, b = d / "hand.mcap", d / "hand_x2.mcap"
    write_hand_log(a)
    write_hand_log(b, red_scale=2.0)
    return a, b


def _hand_expected() -> dict[str, object]:
    """Every number worked out by hand from the table above (no call into tiltlink.review)."""
    return {
        "duration_s": 1.9,
        "errors": {
            "window": "scenario",
            "window_s": [0.5, 1.4],
            "samples": 10,
            # squares 100 + 36 + 9 + 6.25 + 6 x 1 = 157.25 over 10 samples
            "red_rms_deg": math.sqrt(15.725),
            "red_max_deg": 10.0,
            # 25 + 16 + 9 + 4 + 6 x 1 = 60
            "yaw_rms_deg": math.sqrt(6.0),
            "yaw_max_deg": 5.0,
            # 3 x 0.25 + 7 x 0.0004 = 0.7528
            "pos_rms_m": math.sqrt(0.07528),
            "pos_max_m": 0.5,
            "pos_rms_xyz_m": [math.sqrt(0.027), math.sqrt(0.048), math.sqrt(0.00028)],
            "red_max_all_deg": 30.0,
            "pos_max_all_m": 2.0,
        },
        "settle": {
            "pos_band_m": 0.05,
            "att_band_deg": 2.0,
            "pos_s": 0.3,  # last |e| > 0.05 m at t = 0.7 s: settled from the next sample, 0.8 - 0.5
            "red_s": 0.4,  # last > 2 deg: 2.5 deg at t = 0.8 s -> 0.9 - 0.5
            "yaw_s": 0.3,  # last > 2 deg: -3 deg at t = 0.7 s (2 deg is inside the band) -> 0.8 - 0.5
        },
        "loop": {
            "cycles": 20,
            "period_mean_s": 0.1,  # (9 x 0.09 + 9 x 0.11 + 0.1) / 19
            "period_jitter_s": math.sqrt(18 * 0.01**2 / 19),  # 18 samples 0.01 from the mean, one on it
            "period_p99_s": 0.11,  # nearest rank ceil(0.99 x 19) = 19: the largest
            "period_max_s": 0.11,  # not row 0's 5 s
            "late_cycles": 2,
            "late_fraction": 0.1,
            "compute_mean_s": (19 * 0.002 + 0.008) / 20,
            "compute_p99_s": 0.008,
            "compute_max_s": 0.008,
            "telemetry_age_mean_s": (19 * 0.001 + 0.05) / 20,
            "telemetry_age_max_s": 0.05,
        },
        "allocation": {
            "cycles": 20,
            "tilt_limited_fraction": 0.1,
            "thrust_limited_fraction": 0.2,
            "yaw_limited_fraction": 0.05,
        },
        "motors": [(0.0, 0.3), (0.2, 0.0), (0.0, 0.1), (0.0, 0.0)],  # (at u_min, at u_max) [s] of 2.0 s
        "offboard": {"setpoints": 14, "max_gap_s": 0.7, "max_gap_at_s": 0.7, "gaps_over_0_5_s": 1, "ok": False},
        "events": [(0.0, "INFO", "connected"), (0.4, "INFO", "armed"), (1.55, "WARN", "failsafe: offboard lost")],
    }


def _assert_close(got: object, want: object, path: str = "") -> None:
    if isinstance(want, dict):
        assert isinstance(got, dict), path
        for key, value in want.items():
            _assert_close(got[key], value, f"{path}.{key}")
    elif isinstance(want, list | tuple):
        assert isinstance(got, list | tuple) and len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want)):
            _assert_close(g, w, f"{path}[{i}]")
    elif want is None or isinstance(want, bool | str | int):
        assert got == want, f"{path}: {got!r} != {want!r}"
    else:
        # log times are ~1.7e9 s: converting them to flight time leaves ~1e-7 s of rounding
        assert got == pytest.approx(want, rel=1e-9, abs=1e-6), f"{path}: {got!r} != {want!r}"


def test_hand_computed_log_gives_the_hand_computed_review(hand_logs: tuple[Path, Path]) -> None:
    s = summarize(read_log(hand_logs[0]))
    want = _hand_expected()
    for key in ("duration_s", "errors", "settle", "loop", "allocation", "offboard"):
        _assert_close(s[key], want[key], key)
    motors = s["saturation"]["motors"]
    assert [m["motor"] for m in motors] == [1, 2, 3, 4]
    _assert_close([(m["at_min_s"], m["at_max_s"]) for m in motors], want["motors"], "motors")
    _assert_close([m["at_max_fraction"] for m in motors], [0.15, 0.0, 0.05, 0.0], "at_max_fraction")  # of 2 s
    _assert_close([(e["t"], e["level"], e["message"]) for e in s["events"]], want["events"], "events")
    assert s["rates"]["/tiltlink/state"]["count"] == HN
    assert s["rates"]["/tiltlink/state"]["rate_hz"] == pytest.approx(10.0, rel=1e-6)  # 19 gaps in 1.9 s
    att = s["mavlink"]["in"]["ATTITUDE_QUATERNION"]
    assert att["count"] == 10 and att["rate_hz"] == pytest.approx(5.0, rel=1e-6)  # 9 gaps in 1.8 s
    sp = s["mavlink"]["out"]["SET_ATTITUDE_TARGET"]
    assert sp["count"] == 14 and sp["max_gap_s"] == pytest.approx(0.7, abs=1e-6)


def test_hand_log_settle_bands_from_the_command_line(
    hand_logs: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    """--settle-deg 0.5: the last yaw sample is 1 deg, so yaw never settles; reduced attitude settles only
    once it is inside 0.5 deg, which it never is either (1 deg to the end). --settle-pos 0.5 m: the 0.5 m
    samples are inside the band, so position is settled from the window start."""
    assert main([str(hand_logs[0]), "--json", "--settle-deg", "0.5", "--settle-pos", "0.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["settle"] == {"pos_band_m": 0.5, "att_band_deg": 0.5, "pos_s": 0.0, "red_s": None, "yaw_s": None}
    assert main([str(hand_logs[0]), "--json", "--settle-deg", "3.0"]) == 0
    out = json.loads(capsys.readouterr().out)
    # 3 deg is inside a 3 deg band: the last sample outside is 6 deg (red) and 4 deg (yaw), both at t = 0.6 s
    assert out["settle"]["red_s"] == pytest.approx(0.2, abs=1e-9)
    assert out["settle"]["yaw_s"] == pytest.approx(0.2, abs=1e-9)
    _assert_close(out["errors"], _hand_expected()["errors"], "json errors")  # JSON carries the same numbers
    assert out["complete"] is True and out["run"]["scenario"] == "step" and out["run"]["law"] == "tilt"
