"""PX4's own log beside ours: ``tiltlink review RUN.mcap --ulog PX4.ulg`` (read with ``pyulog``).

Alignment: PX4 stamps every ULog sample on its boot clock [us]. Two ways onto tiltlink's flight clock ``t``:

- ``utc`` (wall clock): when the ULog carries UTC (``sensor_gps`` / ``vehicle_gps_position.time_utc_usec``)
  and our recording's log times are Unix time (metadata ``log_time = unix``, real-time flights), PX4's
  UTC - boot offset and our log time - ``t`` offset put both on the wall clock;
- ``boot_clock``: otherwise, our ``t`` is the autopilot's own clock (MAVLink ``time_boot_ms``, uORB
  ``timestamp``), so a ULog time [s] is a ``t`` as it is.

When both are possible the ``utc`` alignment is used and ``boot_clock_disagreement_s`` says how far apart the
two are (the MAVLink link latency plus the GPS clock's error). Then, over the overlap of the two logs:

- ``rates``: what tiltlink commanded (``/tiltlink/control.rates_sp``, FLU) against ``vehicle_rates_setpoint``
  (FRD, converted), RMS and max difference per axis;
- ``motors``: ``actuator_motors`` per rotor (mean, time at 0 / 1) and, in ``motors`` output, against the
  commands tiltlink sent;
- ``attitude``: PX4's ``vehicle_attitude`` against tiltlink's desired attitude ``q_d``: the reduced-attitude
  and yaw error angles as PX4 estimated them (paper eq. 18-20), and against the state tiltlink used;
- ``position``: ``vehicle_local_position`` against tiltlink's reference: the position error as PX4 estimated it;
- ``failsafe``: ``vehicle_status.failsafe`` and every ``failsafe_flags`` field that was ever set (first time);
- ``saturation``: ``control_allocator_status``: fraction of samples whose torque / thrust set point was not
  achieved, per-motor saturation, beside tiltlink's own allocation flags.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tiltlink.control.attitude_error import attitude_error, reduced_angle, yaw_angle
from tiltlink.log.read import LogFile
from tiltlink.wire.frames import quat_ned_frd_to_nwu_flu

TOPICS = (
    "vehicle_rates_setpoint",
    "actuator_motors",
    "vehicle_attitude",
    "vehicle_local_position",
    "vehicle_status",
    "failsafe_flags",
    "control_allocator_status",
    "sensor_gps",
    "vehicle_gps_position",
)


class UlogError(Exception):
    """The ULog cannot be read, or shares no time with the recording."""


@dataclass
class Px4Comparison:
    """The numbers (``summary``, JSON-ready) and the aligned series for the plot (name -> (t, values))."""

    summary: dict[str, Any]
    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


def read_ulog(path: str | Path) -> Any:
    """The parsed ULog (only the topics used here). UlogError when missing or not a ULog."""
    try:
        from pyulog import ULog
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise UlogError("--ulog needs pyulog: pip install pyulog") from exc
    try:
        return ULog(str(path), list(TOPICS))
    except FileNotFoundError:
        raise UlogError(f"cannot read {path}: no such file") from None
    except Exception as exc:  # pyulog raises bare Exception / struct errors for a file that is not a ULog
        raise UlogError(f"{path} is not a ULog file ({exc})") from None


def _topic(ulog: Any, name: str) -> dict[str, np.ndarray] | None:
    """The first instance of a topic as field -> array, with ``t_px4`` [s]; None when not logged."""
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0 and len(d.data["timestamp"]):
            out = {k: np.asarray(v) for k, v in d.data.items()}
            out["t_px4"] = out["timestamp"].astype(np.float64) * 1e-6
            return out
    return None


def _cols(d: dict[str, np.ndarray], name: str, n: int) -> np.ndarray:
    """Array fields ``name[0]`` .. ``name[n-1]`` as an (N, n) float array."""
    return np.stack([d[f"{name}[{i}]"].astype(np.float64) for i in range(n)], axis=1)


def _ours(log: LogFile, topic: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    msgs = [m for m in log.messages(topic) if key in m]
    t = np.array([m["t"] for m in msgs], dtype=np.float64)
    v = np.array([m[key] for m in msgs], dtype=np.float64)
    return t, v


def _hold(t: np.ndarray, v: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Zero-order hold of samples (t, v) at times ``at`` (the newest sample at or before each)."""
    i = np.clip(np.searchsorted(t, at, side="right") - 1, 0, len(t) - 1)
    return v[i]


def _rms(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def _max(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if x.size else None


def align(log: LogFile, ulog: Any) -> dict[str, Any]:
    """How ULog times map onto our flight clock: ``t = t_px4 + offset_s`` (module doc)."""
    boot = {"method": "boot_clock", "offset_s": 0.0}
    ours: float | None = None
    states = log.raw.get("/tiltlink/state", [])
    if log.tiltlink_metadata.get("log_time") == "unix" and states:
        ts = log.messages("/tiltlink/state")
        ours = float(np.median([r[0] * 1e-9 - m["t"] for r, m in zip(states, ts, strict=True)]))
    utc: float | None = None
    for name in ("sensor_gps", "vehicle_gps_position"):
        gps = _topic(ulog, name)
        if gps is not None and "time_utc_usec" in gps:
            ok = gps["time_utc_usec"] > 0
            if ok.any():
                utc = float(np.median(gps["time_utc_usec"][ok] * 1e-6 - gps["t_px4"][ok]))
                break
    if ours is None or utc is None:
        boot["note"] = "no UTC in the ULog" if utc is None else "our log times are not Unix time (lockstep?)"
        return boot
    offset = utc - ours
    return {"method": "utc", "offset_s": offset, "boot_clock_disagreement_s": offset}


def compare(log: LogFile, ulog: Any, ulog_path: str | Path = "") -> Px4Comparison:
    """What tiltlink commanded against what PX4 did, on our flight clock (module doc)."""
    al = align(log, ulog)
    off = al["offset_s"]
    t_state, _ = _ours(log, "/tiltlink/state", "t")
    if not len(t_state):
        raise UlogError(f"{log.path}: no control cycles to compare with")
    t0, t1 = float(t_state[0]), float(t_state[-1])
    topics = {n: len(d["t_px4"]) for n in TOPICS if (d := _topic(ulog, n)) is not None}
    out: dict[str, Any] = {"file": str(ulog_path), "alignment": al, "window_s": [t0, t1], "topics": topics}
    series: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def window(name: str) -> tuple[dict[str, np.ndarray], np.ndarray] | None:
        d = _topic(ulog, name)
        if d is None:
            return None
        t = d["t_px4"] + off
        sel = (t >= t0) & (t <= t1)
        if not sel.any():
            return None
        return {k: v[sel] for k, v in d.items()}, t[sel]

    # body rates: commanded by tiltlink vs PX4's rate set point (FRD -> FLU)
    if (w := window("vehicle_rates_setpoint")) is not None:
        d, t = w
        px4 = np.stack([d["roll"], -d["pitch"], -d["yaw"]], axis=1).astype(np.float64)
        rates: dict[str, Any] = {"samples": len(t)}
        tc, sp = _ours(log, "/tiltlink/control", "rates_sp")
        if len(tc):
            diff = px4 - _hold(tc, sp, t)
            rates["diff_rms_rad_s"] = [_rms(diff[:, i]) for i in range(3)]
            rates["diff_max_rad_s"] = [_max(diff[:, i]) for i in range(3)]
            series["rates_tiltlink"] = (t, _hold(tc, sp, t))
        series["rates_px4"] = (t, px4)
        out["rates"] = rates

    # motors: PX4's outputs (and tiltlink's commands in motors output)
    n_rotors = int(log.tiltlink_metadata.get("n_rotors", "4") or 4)
    if (w := window("actuator_motors")) is not None:
        d, t = w
        m = _cols(d, "control", n_rotors)
        motors: dict[str, Any] = {
            "samples": len(t),
            "mean": [float(np.nanmean(m[:, i])) for i in range(n_rotors)],
            "at_max_fraction": [float(np.mean(m[:, i] >= 0.999)) for i in range(n_rotors)],
            "at_min_fraction": [float(np.mean(m[:, i] <= 0.001)) for i in range(n_rotors)],
        }
        if log.tiltlink_metadata.get("output") == "motors":
            tc, cmds = _ours(log, "/tiltlink/control", "commands")
            if len(tc) and cmds.shape[1] >= n_rotors:
                diff = m - _hold(tc, cmds[:, :n_rotors], t)
                motors["vs_commanded_rms"] = [_rms(diff[:, i]) for i in range(n_rotors)]
        series["motors_px4"] = (t, m)
        out["motors"] = motors

    # attitude: PX4's estimate against tiltlink's desired attitude and the state it used
    if (w := window("vehicle_attitude")) is not None:
        d, t = w
        q_px4 = [quat_ned_frd_to_nwu_flu(tuple(q)) for q in _cols(d, "q", 4)]
        tr, q_d = _ours(log, "/tiltlink/reference", "q_d")
        _, q_st = _ours(log, "/tiltlink/state", "q")
        q_d_at, q_st_at = _hold(tr, q_d, t), _hold(t_state, q_st, t)
        red, yaw, est = [], [], []
        for q, qd, qs in zip(q_px4, q_d_at, q_st_at, strict=True):
            e = attitude_error(q, tuple(qd))
            red.append(math.degrees(reduced_angle(e)))
            yaw.append(math.degrees(yaw_angle(e)))
            est.append(math.degrees(2.0 * math.acos(min(1.0, abs(float(np.dot(q, qs)))))))
        r, y = np.array(red), np.array(yaw)
        out["attitude"] = {
            "samples": len(t),
            "red_rms_deg": _rms(r),
            "red_max_deg": _max(r),
            "yaw_rms_deg": _rms(y),
            "yaw_max_deg": _max(y),
            "vs_tiltlink_state_max_deg": _max(np.array(est)),
        }
        series["attitude_err_deg"] = (t, np.stack([r, y], axis=1))

    # position: PX4's estimate against tiltlink's reference (NED -> NWU)
    if (w := window("vehicle_local_position")) is not None:
        d, t = w
        p = np.stack([d["x"], -d["y"], -d["z"]], axis=1).astype(np.float64)
        tr, p_ref = _ours(log, "/tiltlink/reference", "p")
        _, p_st = _ours(log, "/tiltlink/state", "p")
        ref_at = np.stack([np.interp(t, tr, p_ref[:, i]) for i in range(3)], axis=1)
        e = np.linalg.norm(ref_at - p, axis=1)
        st = np.linalg.norm(_hold(t_state, p_st, t) - p, axis=1)
        out["position"] = {
            "samples": len(t),
            "err_rms_m": _rms(e),
            "err_max_m": _max(e),
            "vs_tiltlink_state_max_m": _max(st),
        }
        series["position_err_m"] = (t, e)

    out["failsafe"] = _failsafe(window("vehicle_status"), window("failsafe_flags"))
    if (w := window("control_allocator_status")) is not None:
        d, t = w
        torque_ok = d["torque_setpoint_achieved"].astype(bool)
        thrust_ok = d["thrust_setpoint_achieved"].astype(bool)
        sat = _cols(d, "actuator_saturation", n_rotors) if f"actuator_saturation[{n_rotors - 1}]" in d else None
        ctl = log.messages("/tiltlink/control")
        out["saturation"] = {
            "samples": len(t),
            "torque_not_achieved_fraction": float(np.mean(~torque_ok)),
            "thrust_not_achieved_fraction": float(np.mean(~thrust_ok)),
            "motor_saturated_fraction": None
            if sat is None
            else [float(np.mean(sat[:, i] != 0)) for i in range(n_rotors)],
            "tiltlink_limited_fraction": {
                k: (sum(1 for m in ctl if m[f"{k}_limited"]) / len(ctl) if ctl else None)
                for k in ("tilt", "thrust", "yaw")
            },
        }
        series["allocator_not_achieved"] = (t, np.stack([~torque_ok, ~thrust_ok], axis=1).astype(float))
    return Px4Comparison(out, series)


def _failsafe(status: Any, flags: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"failsafe": None, "first_failsafe_s": None, "flags_set": {}}
    if status is not None:
        d, t = status
        fs = d["failsafe"].astype(bool)
        out["failsafe"] = bool(fs.any())
        out["first_failsafe_s"] = float(t[fs][0]) if fs.any() else None
        out["nav_states"] = sorted({int(x) for x in d["nav_state"]}) if "nav_state" in d else []
    if flags is not None:
        d, t = flags
        for name, v in d.items():
            if name in ("timestamp", "t_px4") or name.startswith("mode_req"):
                continue
            on = v.astype(bool)
            if on.any():
                out["flags_set"][name] = float(t[on][0])
    return out


__all__ = ["TOPICS", "Px4Comparison", "UlogError", "align", "compare", "read_ulog"]
