"""MAVLink telemetry -> the paper's VehicleState, converted from NED/FRD once, with staleness and validity checks.

Sources: attitude and body rates from ATTITUDE_QUATERNION (PX4) or HIL_STATE_QUATERNION (a simulator's ground
truth); position and velocity from LOCAL_POSITION_NED or ODOMETRY (PX4), or from HIL_STATE_QUATERNION
(lat/lon/alt relative to the first fix, flat earth; velocities cm/s). Each group keeps the message's own time
[s] (the flight clock in lockstep) and its arrival time [s, wall clock].

``problem(now)`` says why the newest data must not be used for control (None when it may): too old, not
finite, or a quaternion that is not unit length.
"""

from __future__ import annotations

import math
from typing import Any

from tiltlink.link.frames import body_frd_to_flu, quat_ned_frd_to_nwu_flu, vec_ned_to_nwu
from tiltlink.link.mavlink.framing import RawMessage, mavlink

EARTH_RADIUS = 6371000.0  # [m] mean radius, as PX4 map projection, for lat/lon -> north/east
_DEG7 = math.pi / 180.0 * 1e-7
_MAV_FRAME_BODY_FRD = 12
_HIL_STATE_QUATERNION = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
_ATTITUDE_QUATERNION = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
_LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
_HIL_SENSOR = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
#: messages the telemetry reads straight from the unpacked payload (Link(raw_ids=RAW_IDS))
RAW_IDS = frozenset((_HIL_STATE_QUATERNION, _ATTITUDE_QUATERNION, _LOCAL_POSITION_NED, _HIL_SENSOR))


def _finite(xs: tuple[float, ...]) -> bool:
    """All finite (a sum is NaN/inf when any term is; a finite overflow to inf also counts as invalid)."""
    return math.isfinite(sum(xs))


def _rotate_frd_to_ned(q: tuple[float, float, float, float], v: tuple[float, float, float]) -> tuple:
    """Body FRD vector -> NED with the Hamilton body->earth quaternion q = (w, x, y, z)."""
    w, x, y, z = q
    vx, vy, vz = v
    # v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (
        vx + 2.0 * (w * cx + y * cz - z * cy),
        vy + 2.0 * (w * cy + z * cx - x * cz),
        vz + 2.0 * (w * cz + x * cy - y * cx),
    )


class Telemetry:
    """The newest attitude/rates and position/velocity of the vehicle, in the paper's frames.

    ``max_age`` [s]: older data is stale. ``unit_tol`` [-]: allowed | |q| - 1 |.
    """

    def __init__(self, max_age: float = 0.05, unit_tol: float = 1e-3) -> None:
        self.max_age = float(max_age)
        self.unit_tol = float(unit_tol)
        self.q: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
        self.w: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.p: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.v: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.t_att = -math.inf  # message time [s]
        self.t_pos = -math.inf
        self.t_clock = -math.inf  # newest simulator time seen (HIL_SENSOR / HIL_STATE_QUATERNION) [s]
        self.arr_att = -math.inf  # arrival [s] on the caller's clock
        self.arr_pos = -math.inf
        self.n_att = 0
        self.n_pos = 0
        self.t_att_first = math.nan  # message time of the first sample [s]
        self.t_pos_first = math.nan
        self.origin: tuple[float, float, float] | None = None  # lat [rad], lon [rad], alt [m] of first fix
        self._bad = ""  # why the last message was rejected ("" = fine)
        self._lpn_seen = False  # LOCAL_POSITION_NED arrives: ODOMETRY is then ignored

    @property
    def t_now(self) -> float:
        """The flight clock [s]: the newest attitude time, or the simulator's newest step time if later."""
        return self.t_clock if self.t_clock > self.t_att else self.t_att

    @property
    def have_attitude(self) -> bool:
        return self.n_att > 0

    @property
    def have_position(self) -> bool:
        return self.n_pos > 0

    def update(self, m: Any, now: float) -> bool:
        """Take one message (any type); True when it carried attitude (the control trigger)."""
        if type(m) is RawMessage:
            trig = self._update_raw(m.msg_id, m.values, now)
        else:
            trig = self._update_msg(m, now)
        if self.t_att_first != self.t_att_first and self.n_att:  # NaN: first sample
            self.t_att_first = self.t_att
        if self.t_pos_first != self.t_pos_first and self.n_pos:
            self.t_pos_first = self.t_pos
        return trig

    def _update_msg(self, m: Any, now: float) -> bool:
        name = m.get_type()
        if name == "HIL_STATE_QUATERNION":
            self._attitude(tuple(m.attitude_quaternion), (m.rollspeed, m.pitchspeed, m.yawspeed))
            lat, lon, alt = m.lat * _DEG7, m.lon * _DEG7, m.alt * 1e-3
            if self.origin is None:
                self.origin = (lat, lon, alt)
            lat0, lon0, alt0 = self.origin
            ned = ((lat - lat0) * EARTH_RADIUS, (lon - lon0) * EARTH_RADIUS * math.cos(lat0), alt0 - alt)
            vel = (m.vx * 1e-2, m.vy * 1e-2, m.vz * 1e-2)
            self._position(ned, vel)
            t = m.time_usec * 1e-6
            self.t_att = self.t_pos = t
            self.arr_att = self.arr_pos = now
            return True
        if name == "ATTITUDE_QUATERNION":
            self._attitude((m.q1, m.q2, m.q3, m.q4), (m.rollspeed, m.pitchspeed, m.yawspeed))
            self.t_att = m.time_boot_ms * 1e-3
            self.arr_att = now
            return True
        if name == "LOCAL_POSITION_NED":
            if not self._lpn_seen:  # switching from the ODOMETRY fallback: rates count from here
                self._lpn_seen, self.n_pos, self.t_pos_first = True, 0, math.nan
            self._position((m.x, m.y, m.z), (m.vx, m.vy, m.vz))
            self.t_pos = m.time_boot_ms * 1e-3
            self.arr_pos = now
            return False
        if name == "ODOMETRY" and not self._lpn_seen:  # fallback only: never mix two position sources
            vel = (m.vx, m.vy, m.vz)
            if m.child_frame_id == _MAV_FRAME_BODY_FRD:
                vel = _rotate_frd_to_ned(tuple(m.q), vel)
            self._position((m.x, m.y, m.z), vel)
            self.t_pos = m.time_usec * 1e-6
            self.arr_pos = now
            return False
        return False

    def _update_raw(self, msg_id: int, t: tuple, now: float) -> bool:
        """Fast path: the payload in wire order (see pymavlink's unpacker formats in the comments)."""
        if msg_id == _HIL_SENSOR:  # <Q fff fff fff ffff I B: only its time, the simulator's lockstep tick
            ts = t[0] * 1e-6
            if ts > self.t_clock:
                self.t_clock = ts
            return False
        if msg_id == _HIL_STATE_QUATERNION:  # <Q 4f fff iii hhh HH hhh
            self._attitude((t[1], t[2], t[3], t[4]), (t[5], t[6], t[7]))
            lat, lon, alt = t[8] * _DEG7, t[9] * _DEG7, t[10] * 1e-3
            if self.origin is None:
                self.origin = (lat, lon, alt)
            lat0, lon0, alt0 = self.origin
            ned = ((lat - lat0) * EARTH_RADIUS, (lon - lon0) * EARTH_RADIUS * math.cos(lat0), alt0 - alt)
            self._position(ned, (t[11] * 1e-2, t[12] * 1e-2, t[13] * 1e-2))
            self.t_att = self.t_pos = t[0] * 1e-6
            if self.t_att > self.t_clock:
                self.t_clock = self.t_att
            self.arr_att = self.arr_pos = now
            return True
        if msg_id == _ATTITUDE_QUATERNION:  # <I ffff fff 4f
            self._attitude((t[1], t[2], t[3], t[4]), (t[5], t[6], t[7]))
            self.t_att = t[0] * 1e-3
            self.arr_att = now
            return True
        if msg_id == _LOCAL_POSITION_NED:  # <I fff fff
            if not self._lpn_seen:  # switching from the ODOMETRY fallback: rates count from here
                self._lpn_seen, self.n_pos, self.t_pos_first = True, 0, math.nan
            self._position((t[1], t[2], t[3]), (t[4], t[5], t[6]))
            self.t_pos = t[0] * 1e-3
            self.arr_pos = now
            return False
        return False

    def _attitude(self, q_ned: tuple, w_frd: tuple) -> None:
        q = quat_ned_frd_to_nwu_flu(q_ned)
        w = body_frd_to_flu(w_frd)
        if not (_finite(q) and _finite(w)):
            self._bad = "attitude or rates not finite"
            self.q, self.w = (math.nan,) * 4, (math.nan,) * 3
        else:
            self.q, self.w = q, w
            n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            self._bad = "" if abs(n - 1.0) <= self.unit_tol else f"attitude quaternion not unit (|q| = {n:.4g})"
        self.n_att += 1

    def _position(self, p_ned: tuple, v_ned: tuple) -> None:
        p, v = vec_ned_to_nwu(p_ned), vec_ned_to_nwu(v_ned)
        if not (_finite(p) and _finite(v)):
            self._bad = "position or velocity not finite"
        self.p, self.v = p, v
        self.n_pos += 1

    def flight_rates(self) -> dict[str, float]:
        """Attitude and position samples per second of the peer's clock [Hz] (lockstep: per simulated s)."""
        out = {}
        for name, n, t0, t1 in (
            ("attitude", self.n_att, self.t_att_first, self.t_att),
            ("position", self.n_pos, self.t_pos_first, self.t_pos),
        ):
            span = t1 - t0
            out[name] = round((n - 1) / span, 1) if n > 1 and span > 0 else 0.0
        return out

    def problem(self, now: float, lockstep: bool = False) -> str | None:
        """Why the newest telemetry must not be used for control at ``now``, or None.

        Real time: ``now`` is on the arrival clock and both groups must be younger than ``max_age``.
        Lockstep: ``now`` is the newest message time and the older group must lag it by at most ``max_age``.
        """
        if not self.n_att:
            return "no attitude telemetry yet"
        if not self.n_pos:
            return "no position telemetry yet"
        if self._bad:
            return self._bad
        if not (_finite(self.q) and _finite(self.w) and _finite(self.p) and _finite(self.v)):
            return "telemetry not finite"
        if lockstep:
            age = now - min(self.t_att, self.t_pos)
            older_att = self.t_att <= self.t_pos
        else:
            age = now - min(self.arr_att, self.arr_pos)
            older_att = self.arr_att <= self.arr_pos
        if not age <= self.max_age:
            which = "attitude" if older_att else "position"
            return f"{which} telemetry stale ({age * 1e3:.0f} ms old, limit {self.max_age * 1e3:.0f} ms)"
        return None

    def age(self, now: float) -> float:
        """Age [s] of the older of the two groups at ``now`` (caller's clock)."""
        return now - min(self.arr_att, self.arr_pos)


__all__ = ["EARTH_RADIUS", "RAW_IDS", "Telemetry"]
