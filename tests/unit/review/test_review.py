"""`tiltlink review`: the numbers match values computed directly from a synthetic log with known content."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from tiltlink.link.mavlink.vehicle import wire_record
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.review.report import main
from tiltlink.review.summary import summarize
from tiltlink.wire.mavlink import mavlink

N = 4000  # 4 s at 1 kHz
EPOCH_NS = 1_700_000_000_000_000_000  # log times are wall-clock-like; flight time t starts at 0
U_MIN, U_MAX = 0.2, 3.4
LATE = (100, 2000, 3999)
GAP = (2.0, 2.8)  # no set point sent in this interval [s]


def _t(k: int) -> float:
    return k / 1000.0


def _phase(t: float) -> str:
    return "takeoff" if t < 1.0 else ("scenario" if t < 3.0 else "land")


def _red(t: float, scale: float) -> float:
    return 20.0 if t < 1.0 else scale * 10.0 * math.exp(-(t - 1.0) / 0.2)


def _yaw(t: float) -> float:
    return 4.0 * math.cos(2.0 * math.pi * t)


def _pos(t: float) -> tuple[float, float, float]:
    return (0.1 * math.exp(-(t - 1.0)) if t >= 1.0 else 0.5, -0.02, 0.0)


def _u(t: float) -> list[float]:
    return [U_MAX if 1.0 <= t < 1.5 else 1.0, U_MIN if t < 0.25 else 1.0, 1.0, 1.0]


def write_synthetic(path: Path, scale: float = 1.0) -> None:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    meta = {
        "scenario": "step",
        "law": "tilt",
        "allocation": "prioritized",
        "output": "rates",
        "u_min": U_MIN,
        "u_max": U_MAX,
        "n_rotors": 4,
    }
    with Recorder(path, {k: str(v) for k, v in meta.items()}) as rec:
        rec.event(EPOCH_NS, "INFO", "connected")
        for k in range(N):
            t = _t(k)
            t_ns = EPOCH_NS + k * 1_000_000
            if k == 500:
                rec.event(t_ns, "INFO", "armed")
            rec.log(
                "/tiltlink/state", t_ns, {"t": t, "p": [0, 0, 1], "v": [0, 0, 0], "q": [1, 0, 0, 0], "w": [0, 0, 0]}
            )
            rec.log(
                "/tiltlink/reference",
                t_ns,
                {
                    "t": t,
                    "phase": _phase(t),
                    "p": [0, 0, 1],
                    "v": [0, 0, 0],
                    "a": [0, 0, 0],
                    "yaw": 0.0,
                    "q_d": [1, 0, 0, 0],
                    "w_d": [0, 0, 0],
                    "dw_d": [0, 0, 0],
                },
            )
            e = _pos(t)
            rec.log(
                "/tiltlink/errors",
                t_ns,
                {"t": t, "red_deg": _red(t, scale), "yaw_deg": _yaw(t), "pos": e, "pos_norm": math.hypot(*e)},
            )
            rec.log(
                "/tiltlink/control",
                t_ns,
                {
                    "t": t,
                    "v_des": [5, 0, 0, 0],
                    "v_applied": [5, 0, 0, 0],
                    "u": _u(t),
                    "commands": [0, 0, 0, 0.5],
                    "tilt_limited": k % 10 == 0,
                    "thrust_limited": k < 400,
                    "yaw_limited": False,
                },
            )
            rec.log(
                "/tiltlink/timing",
                t_ns,
                {
                    "t": t,
                    "period_s": 0.001 + 0.0001 * (-1) ** k,
                    "compute_s": 1e-4 + 1e-6 * (k % 7),
                    "telemetry_age_s": 2e-4,
                    "late": k in LATE,
                },
            )
            if k % 10 == 0:
                m = mavlink.MAVLink_attitude_quaternion_message(k, 1, 0, 0, 0, 0, 0, 0, [0, 0, 0, 0])
                m.pack(mav)
                rec.log_wire("in", t_ns, wire_record(m))
            if not GAP[0] < t < GAP[1]:
                m = mavlink.MAVLink_set_attitude_target_message(k, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.5)
                m.pack(mav)
                rec.log_wire("out", t_ns, wire_record(m))
        rec.event(EPOCH_NS + 3_500_000_000, "WARN", "failsafe: offboard lost")


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("review")
    a, b = d / "tilt.mcap", d / "conventional.mcap"
    write_synthetic(a)
    write_synthetic(b, scale=2.0)
    return a, b


# --- a small log whose every reviewed number is worked out by hand ------------------------------------------
# 20 cycles at 10 Hz: t = 0.0 .. 1.9 s. Rows 0-4 take off, 5-14 fly the scenario (t 0.5 .. 1.4 s), 15-19 land.
HN = 20
HAND_RED = [10.0, 6.0, 3.0, 2.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]  # scenario rows 5..14 [deg]
HAND_YAW = [-5.0, 4.0, -3.0, 2.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0]  # [deg], signed: review uses |e|
HAND_POS = [(0.3, 0.4, 0.0)] * 3 + [(0.0, 0.0, 0.02)] * 7  # [m], norms 0.5 then 0.02
HAND_PERIOD = [5.0] + [0.09, 0.11] * 9 + [0.1]  # row 0 has no previous cycle: review must ignore its period
HAND_LATE = {3, 17}
HAND_SETPOINT_GAP = range(8, 14)  # rows without a set point: t 0.8 .. 1.3 s


def write_hand_log(path: Path, red_scale: float = 1.0) -> None:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    meta = {"scenario": "step", "law": "tilt", "u_min": U_MIN, "u_max": U_MAX, "n_rotors": 4}
    with Recorder(path, {k: str(v) for k, v in meta.items()}) as rec:
        rec.event(EPOCH_NS, "INFO", "connected")
        for k in range(HN):
            t, t_ns = k / 10, EPOCH_NS + k * 100_000_000
            if k == 4:
                rec.event(t_ns, "INFO", "armed")
            if k == 16:
                rec.event(EPOCH_NS + 1_550_000_000, "WARN", "failsafe: offboard lost")
            phase = "takeoff" if k < 5 else ("scenario" if k < 15 else "land")
            state = {"t": t, "p": [0, 0, 1], "v": [0, 0, 0], "q": [1, 0, 0, 0], "w": [0, 0, 0]}
            rec.log("/tiltlink/state", t_ns, state)
            rec.log(
                "/tiltlink/reference",
                t_ns,
                {
                    "t": t,
                    "phase": phase,
                    "p": [0, 0, 1],
                    "v": [0, 0, 0],
                    "a": [0, 0, 0],
                    "yaw": 0.0,
                    "q_d": [1, 0, 0, 0],
                    "w_d": [0, 0, 0],
                    "dw_d": [0, 0, 0],
                },
            )
            i = k - 5
            red = red_scale * HAND_RED[i] if 0 <= i < 10 else 30.0  # 30 deg outside the window only
            yaw = HAND_YAW[i] if 0 <= i < 10 else 90.0
            pos = HAND_POS[i] if 0 <= i < 10 else (2.0, 0.0, 0.0)
            norm = (0.5 if i < 3 else 0.02) if 0 <= i < 10 else 2.0
            rec.log("/tiltlink/errors", t_ns, {"t": t, "red_deg": red, "yaw_deg": yaw, "pos": pos, "pos_norm": norm})
            u = [
                U_MAX if k in (5, 6, 7) else 1.0,  # motor 1 at u_max for 3 cycles: 0.3 s
                U_MIN if k < 2 else 1.0,  # motor 2 at u_min for 2 cycles: 0.2 s
                U_MAX if k == HN - 1 else 1.0,  # motor 3 at u_max in the last cycle only: 0.1 s (median gap)
                1.0,
            ]
            rec.log(
                "/tiltlink/control",
                t_ns,
                {
                    "t": t,
                    "v_des": [5, 0, 0, 0],
                    "v_applied": [5, 0, 0, 0],
                    "u": u,
                    "commands": [0, 0, 0, 0.5],
                    "tilt_limited": k in (5, 6),
                    "thrust_limited": k < 4,
                    "yaw_limited": k == 10,
                },
            )
            rec.log(
                "/tiltlink/timing",
                t_ns,
                {
                    "t": t,
                    "period_s": HAND_PERIOD[k],
                    "compute_s": 0.008 if k == 7 else 0.002,
                    "telemetry_age_s": 0.05 if k == 12 else 0.001,
                    "late": k in HAND_LATE,
                },
            )
            if k % 2 == 0:
                m = mavlink.MAVLink_attitude_quaternion_message(k, 1, 0, 0, 0, 0, 0, 0, [0, 0, 0, 0])
                m.pack(mav)
                rec.log_wire("in", t_ns, wire_record(m))
            if k not in HAND_SETPOINT_GAP:
                m = mavlink.MAVLink_set_attitude_target_message(k, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.5)
                m.pack(mav)
                rec.log_wire("out", t_ns, wire_record(m))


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


def _window() -> np.ndarray:
    return np.array([k for k in range(N) if _phase(_t(k)) == "scenario"])


def test_error_statistics_match_direct_computation(logs: tuple[Path, Path]) -> None:
    s = summarize(read_log(logs[0]), settle_pos_m=0.05, settle_deg=2.0)
    ks = _window()
    ts = ks / 1000.0
    red = np.array([_red(t, 1.0) for t in ts])
    yaw = np.abs([_yaw(t) for t in ts])
    pos = np.array([math.hypot(*_pos(t)) for t in ts])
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
