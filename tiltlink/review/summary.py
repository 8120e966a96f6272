"""What the controller did, as numbers read from a flight log (``tiltlink review``; the table and the command
line are in ``tiltlink.review.report``).

The summary reads only what the log says (channels, schemas, metadata; `tiltlink.log.read`):

- duration; message rates and the largest gap per topic and per link message (``mavlink`` / ``zenoh``: by
  direction and message name, from either channel layout), and the largest gap of the offboard set-point stream
  against PX4's rule (more than 2 Hz, i.e. no gap over 0.5 s);
- loop timing: period mean, jitter (standard deviation), max and 99th percentile, late cycles, compute time,
  telemetry age;
- RMS and max of the reduced-attitude error, the yaw error and the position error [deg], [m], over the
  ``scenario`` phase of the mission (the whole log when the reference has no such phase);
- time to settle [s]: from the start of that window until the error stays inside its band
  (``--settle-pos`` [m], ``--settle-deg`` [deg]); null when it never does;
- fraction of control cycles in which each allocation stage (tilt, thrust, yaw) constrained its input;
- per-motor time at u_min and at u_max [s];
- events (connect, arm, mode changes, failsafes, STATUSTEXT, warnings).

"""

from __future__ import annotations

import itertools
import math
import statistics
from collections.abc import Iterable, Sequence
from typing import Any

from tiltlink.log.read import LogFile
from tiltlink.log.schemas import LEVEL_NAMES
from tiltlink.log.stats import percentile
from tiltlink.log.wire_schema import WIRE_DIRECTIONS, WIRE_PROTOCOLS

#: MAVLink messages that keep PX4's offboard mode alive (proof of life) or drive the simulator.
SETPOINT_MESSAGES = frozenset(
    {
        "SET_ATTITUDE_TARGET",
        "SET_ACTUATOR_CONTROL_TARGET",
        "SET_POSITION_TARGET_LOCAL_NED",
        "HIL_ACTUATOR_CONTROLS",
        "/fmu/in/offboard_control_mode",  # over Zenoh (uXRCE-DDS rules): PX4's offboard proof of life
    }
)
#: PX4 asks for offboard set points faster than 2 Hz: a gap above this loses offboard [s].
OFFBOARD_MAX_GAP_S = 0.5

Summary = dict[str, Any]


# --- small numeric helpers ---------------------------------------------------------------------------------
def _rms(xs: Sequence[float]) -> float | None:
    return math.sqrt(math.fsum(x * x for x in xs) / len(xs)) if xs else None


def _max(xs: Iterable[float]) -> float | None:
    xs = list(xs)
    return max(xs) if xs else None


def _mean(xs: Sequence[float]) -> float | None:
    return math.fsum(xs) / len(xs) if xs else None


def _largest_gap(times_s: Sequence[float]) -> tuple[float | None, float | None]:
    """(largest gap [s], time at which it starts [s]) of a sorted time series."""
    if len(times_s) < 2:
        return None, None
    gap, at = max(((b - a, a) for a, b in itertools.pairwise(times_s)), key=lambda g: g[0])
    return gap, at


def _float(meta: dict[str, str], key: str) -> float | None:
    try:
        return float(meta[key])
    except (KeyError, ValueError):
        return None


# --- the summary -------------------------------------------------------------------------------------------
def _clock_offset_s(log: LogFile) -> float:
    """log_time [s] minus flight time t [s], from the first message that carries ``t``."""
    for topic in ("/tiltlink/state", "/tiltlink/timing", "/tiltlink/errors", "/tiltlink/control"):
        raw = log.raw.get(topic)
        if raw:
            return raw[0][0] * 1e-9 - float(log.messages(topic)[0]["t"])
    span = log.time_range_ns
    return span[0] * 1e-9 if span else 0.0


def _window(log: LogFile) -> tuple[float, float, str] | None:
    """(t0, t1, name): the scenario phase of the reference, else the whole flight; None without data."""
    ref = log.messages("/tiltlink/reference")
    ts = [m["t"] for m in ref if m.get("phase") == "scenario"]
    if ts:
        return ts[0], ts[-1], "scenario"
    series = [m["t"] for m in log.messages("/tiltlink/errors")] or [m["t"] for m in ref]
    if series:
        return series[0], series[-1], "all"
    return None


def _settle_time(ts: Sequence[float], es: Sequence[float], band: float, t0: float) -> float | None:
    """Time from t0 until |e| stays within band [s]; None if it is outside at the end."""
    if not ts:
        return None
    last_out = None
    for i, e in enumerate(es):
        if abs(e) > band:
            last_out = i
    if last_out is None:
        return 0.0
    if last_out == len(es) - 1:
        return None
    return ts[last_out + 1] - t0


def _durations(ts: Sequence[float]) -> list[float]:
    """Time each sample stands for [s]: the gap to the next one (the last repeats the median gap)."""
    if not ts:
        return []
    gaps = [b - a for a, b in itertools.pairwise(ts)]
    tail = statistics.median(gaps) if gaps else 0.0
    return [*gaps, tail]


def summarize(log: LogFile, settle_pos_m: float = 0.05, settle_deg: float = 2.0) -> Summary:
    """All review numbers for one log, as a JSON-ready dict (units in the key names)."""
    meta = log.tiltlink_metadata
    offset = _clock_offset_s(log)
    span = log.time_range_ns
    duration = (span[1] - span[0]) * 1e-9 if span else 0.0
    out: Summary = {
        "file": str(log.path),
        "complete": log.complete,
        "warning": log.warning,
        "recovered_messages": log.message_count,
        "run": {
            k: meta.get(k) for k in ("scenario", "law", "allocation", "output", "version", "start_time", "log_time")
        },
        "duration_s": duration,
    }

    # message rates and gaps
    rates: dict[str, Any] = {}
    for topic, raw in log.raw.items():
        ts = [t * 1e-9 - offset for t, _, _ in raw]
        gap, at = _largest_gap(ts) if topic != "/events" else (None, None)  # events are sporadic
        rates[topic] = {
            "count": len(ts),
            "rate_hz": (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 1 and ts[-1] > ts[0] else None,
            "max_gap_s": gap,
            "max_gap_at_s": at,
        }
    out["rates"] = rates
    setpoint_ts: list[float] = []
    for protocol in WIRE_PROTOCOLS:  # per message type, whichever channel layout the log has
        tables: dict[str, dict[str, Any]] = {}
        for direction in WIRE_DIRECTIONS:
            by_name: dict[str, list[float]] = {}
            for frame in log.frames(protocol, direction):
                by_name.setdefault(str(frame.msg.get("name")), []).append(frame.t_ns * 1e-9 - offset)
            table = {}
            for name, ts in sorted(by_name.items()):
                gap, at = _largest_gap(ts)
                rate = (len(ts) - 1) / (ts[-1] - ts[0]) if len(ts) > 1 and ts[-1] > ts[0] else None
                table[name] = {"count": len(ts), "rate_hz": rate, "max_gap_s": gap, "max_gap_at_s": at}
                if direction == "out" and name in SETPOINT_MESSAGES:
                    setpoint_ts.extend(ts)
            tables[direction] = table
        out[protocol] = tables
    setpoint_ts.sort()
    gap, at = _largest_gap(setpoint_ts)
    out["offboard"] = {
        "setpoints": len(setpoint_ts),
        "max_gap_s": gap,
        "max_gap_at_s": at,
        "gaps_over_0_5_s": sum(1 for a, b in itertools.pairwise(setpoint_ts) if b - a > 0.5),
        "ok": (gap is not None and gap <= OFFBOARD_MAX_GAP_S),
    }

    # loop timing
    timing = log.messages("/tiltlink/timing")
    periods = [m["period_s"] for m in timing[1:]]
    computes = [m["compute_s"] for m in timing]
    ages = [m["telemetry_age_s"] for m in timing]
    late = sum(1 for m in timing if m["late"])
    out["loop"] = {
        "cycles": len(timing),
        "period_mean_s": _mean(periods),
        "period_jitter_s": statistics.pstdev(periods) if len(periods) > 1 else None,
        "period_p99_s": percentile(periods, 99),
        "period_max_s": _max(periods),
        "late_cycles": late,
        "late_fraction": late / len(timing) if timing else None,
        "compute_mean_s": _mean(computes),
        "compute_p99_s": percentile(computes, 99),
        "compute_max_s": _max(computes),
        "telemetry_age_mean_s": _mean(ages),
        "telemetry_age_max_s": _max(ages),
    }

    # tracking errors, over the window
    window = _window(log)
    errs = log.messages("/tiltlink/errors")
    if window is not None:
        t0, t1, wname = window
        sel = [m for m in errs if t0 <= m["t"] <= t1]
    else:
        t0, t1, wname = 0.0, 0.0, "none"
        sel = []
    ts = [m["t"] for m in sel]
    red = [abs(m["red_deg"]) for m in sel]
    yaw = [abs(m["yaw_deg"]) for m in sel]
    pos = [m["pos_norm"] for m in sel]
    out["errors"] = {
        "window": wname,
        "window_s": [t0, t1],
        "samples": len(sel),
        "red_rms_deg": _rms(red),
        "red_max_deg": _max(red),
        "yaw_rms_deg": _rms(yaw),
        "yaw_max_deg": _max(yaw),
        "pos_rms_m": _rms(pos),
        "pos_max_m": _max(pos),
        "pos_rms_xyz_m": [_rms([m["pos"][i] for m in sel]) for i in range(3)] if sel else None,
        "red_max_all_deg": _max(abs(m["red_deg"]) for m in errs),
        "pos_max_all_m": _max(m["pos_norm"] for m in errs),
    }
    out["settle"] = {
        "pos_band_m": settle_pos_m,
        "att_band_deg": settle_deg,
        "pos_s": _settle_time(ts, pos, settle_pos_m, t0),
        "red_s": _settle_time(ts, red, settle_deg, t0),
        "yaw_s": _settle_time(ts, yaw, settle_deg, t0),
    }

    # allocation and saturation
    ctl = log.messages("/tiltlink/control")
    n = len(ctl)
    out["allocation"] = {
        "cycles": n,
        **{
            f"{k}_fraction": (sum(1 for m in ctl if m[k]) / n if n else None)
            for k in ("tilt_limited", "thrust_limited", "yaw_limited")
        },
    }
    u_min, u_max = _float(meta, "u_min"), _float(meta, "u_max")
    motors = []
    if ctl and u_min is not None and u_max is not None:
        tol = 1e-6 * max(u_max - u_min, 1e-9)
        dts = _durations([m["t"] for m in ctl])
        total = math.fsum(dts)
        for i in range(len(ctl[0]["u"])):
            lo = math.fsum(dt for dt, m in zip(dts, ctl, strict=True) if m["u"][i] <= u_min + tol)
            hi = math.fsum(dt for dt, m in zip(dts, ctl, strict=True) if m["u"][i] >= u_max - tol)
            motors.append(
                {
                    "motor": i + 1,
                    "at_min_s": lo,
                    "at_max_s": hi,
                    "at_min_fraction": lo / total if total else None,
                    "at_max_fraction": hi / total if total else None,
                }
            )
    out["saturation"] = {"u_min": u_min, "u_max": u_max, "motors": motors}

    # events
    out["events"] = [
        {
            "t": round(t_ns * 1e-9 - offset, 9),
            "level": LEVEL_NAMES.get(int(m.get("level", 0)), "UNKNOWN"),
            "message": m.get("message", ""),
        }
        for (t_ns, _, _), m in zip(log.raw.get("/events", ()), log.messages("/events"), strict=True)
    ]
    return out


# --- text output -------------------------------------------------------------------------------------------


__all__ = ["OFFBOARD_MAX_GAP_S", "SETPOINT_MESSAGES", "Summary", "summarize"]
