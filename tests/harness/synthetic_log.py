"""A synthetic 4 s log at 1 kHz whose content is known in closed form (`write_synthetic`): the reviewed numbers are
computed from the same functions of time (`t_of`, `phase_of`, `red_of`, `yaw_of`, `pos_of`, `u_of`), late cycles
at `LATE`, no set point during `GAP`."""

from __future__ import annotations

import math
from pathlib import Path

from tests.harness.hand_log import (
    EPOCH_NS,
    U_MAX,
    U_MIN,
)
from tiltlink.link.mavlink.vehicle import wire_record
from tiltlink.log.recorder import Recorder
from tiltlink.wire.mavlink import mavlink

N = 4000  # 4 s at 1 kHz
LATE = (100, 2000, 3999)
GAP = (2.0, 2.8)  # no set point sent in this interval [s]


def t_of(k: int) -> float:
    return k / 1000.0


def phase_of(t: float) -> str:
    return "takeoff" if t < 1.0 else ("scenario" if t < 3.0 else "land")


def red_of(t: float, scale: float) -> float:
    return 20.0 if t < 1.0 else scale * 10.0 * math.exp(-(t - 1.0) / 0.2)


def yaw_of(t: float) -> float:
    return 4.0 * math.cos(2.0 * math.pi * t)


def pos_of(t: float) -> tuple[float, float, float]:
    return (0.1 * math.exp(-(t - 1.0)) if t >= 1.0 else 0.5, -0.02, 0.0)


def u_of(t: float) -> list[float]:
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
            t = t_of(k)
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
                    "phase": phase_of(t),
                    "p": [0, 0, 1],
                    "v": [0, 0, 0],
                    "a": [0, 0, 0],
                    "yaw": 0.0,
                    "q_d": [1, 0, 0, 0],
                    "w_d": [0, 0, 0],
                    "dw_d": [0, 0, 0],
                },
            )
            e = pos_of(t)
            rec.log(
                "/tiltlink/errors",
                t_ns,
                {"t": t, "red_deg": red_of(t, scale), "yaw_deg": yaw_of(t), "pos": e, "pos_norm": math.hypot(*e)},
            )
            rec.log(
                "/tiltlink/control",
                t_ns,
                {
                    "t": t,
                    "v_des": [5, 0, 0, 0],
                    "v_applied": [5, 0, 0, 0],
                    "u": u_of(t),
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
