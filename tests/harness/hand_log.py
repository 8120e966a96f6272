"""A small log whose every reviewed number is worked out by hand (`write_hand_log`), with the constants the hand
computation uses."""

from __future__ import annotations

from pathlib import Path

from tiltlink.link.mavlink.vehicle import wire_record
from tiltlink.log.recorder import Recorder
from tiltlink.wire.mavlink import mavlink

U_MIN, U_MAX = 0.2, 3.4
EPOCH_NS = 1_700_000_000_000_000_000  # log times are wall-clock-like; flight time t starts at 0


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
