"""MAVLink telemetry decoded into the link-neutral ``TelemetryState`` (which converts from NED/FRD once).

Sources: attitude and body rates from ATTITUDE_QUATERNION (PX4) or HIL_STATE_QUATERNION (a simulator's ground
truth); position and velocity from LOCAL_POSITION_NED or ODOMETRY (PX4), or from HIL_STATE_QUATERNION
(lat/lon/alt relative to the first fix, flat earth; velocities cm/s). Each group keeps the message's own time
[s] (the flight clock in lockstep) and its arrival time [s, wall clock].

Staleness and validity (``problem(now)``) are the state's (``tiltlink.link.state``).
"""

from __future__ import annotations

import math
from typing import Any

from tiltlink.link.state import TelemetryState
from tiltlink.wire.frames import rotate_frd_to_ned
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.mavlink_framing import RawMessage

EARTH_RADIUS = 6371000.0  # [m] mean radius, as PX4 map projection, for lat/lon -> north/east
_DEG7 = math.pi / 180.0 * 1e-7
_MAV_FRAME_BODY_FRD = 12
_HIL_STATE_QUATERNION = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
_ATTITUDE_QUATERNION = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
_LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
_HIL_SENSOR = mavlink.MAVLINK_MSG_ID_HIL_SENSOR
_ODOMETRY = mavlink.MAVLINK_MSG_ID_ODOMETRY
_TIMESYNC = mavlink.MAVLINK_MSG_ID_TIMESYNC
#: messages the telemetry reads straight from the unpacked payload (Link(raw_ids=RAW_IDS))
RAW_IDS = frozenset((_HIL_STATE_QUATERNION, _ATTITUDE_QUATERNION, _LOCAL_POSITION_NED, _HIL_SENSOR, _ODOMETRY,
                     _TIMESYNC))  # fmt: skip


def wire_index(msg_id: int, field: str) -> int:
    """Where ``field`` of ``msg_id`` starts in the unpacked payload tuple (wire order, arrays flattened, a char
    array one item), from pymavlink's class: the raw path's indices are not written by hand."""
    cls = mavlink.mavlink_map[msg_id]
    k = cls.ordered_fieldnames.index(field)
    return sum(cls.lengths[:k])


# ODOMETRY: <Q fff 4f fff fff 21f 21f BBBBb (time_usec, x y z, q, vx vy vz, rates, covariances, frame ids, ...)
_ODO_T, _ODO_X, _ODO_Q = wire_index(_ODOMETRY, "time_usec"), wire_index(_ODOMETRY, "x"), wire_index(_ODOMETRY, "q")
_ODO_VX, _ODO_CHILD = wire_index(_ODOMETRY, "vx"), wire_index(_ODOMETRY, "child_frame_id")
_TS_TC1, _TS_TS1 = wire_index(_TIMESYNC, "tc1"), wire_index(_TIMESYNC, "ts1")


class Telemetry(TelemetryState):
    """A ``TelemetryState`` fed by MAVLink messages: ``update(message, arrival time)``.

    ``max_age``, ``max_position_age`` [s]: staleness limits (``TelemetryState``). ``unit_tol`` [-]: allowed | |q| - 1 |.
    """

    def _init_source(self) -> None:
        """The fields MAVLink's messages add (``TelemetryState.__init__`` calls this last)."""
        self.origin: tuple[float, float, float] | None = None  # lat [rad], lon [rad], alt [m] of first fix
        self._lpn_seen = False  # LOCAL_POSITION_NED arrives: ODOMETRY is then ignored

    def update(self, m: Any, now: float) -> bool:
        """Take one message (any type); True when it carried attitude (the control trigger)."""
        if type(m) is RawMessage:
            return self.update_raw(m.msg_id, m.values, now)
        return self.update_message(m, now)

    def update_message(self, m: Any, now: float) -> bool:
        """Take one decoded pymavlink message; True when it carried attitude."""
        name = m.get_type()
        if name == "HIL_STATE_QUATERNION":
            self.attitude(tuple(m.attitude_quaternion), (m.rollspeed, m.pitchspeed, m.yawspeed))
            lat, lon, alt = m.lat * _DEG7, m.lon * _DEG7, m.alt * 1e-3
            if self.origin is None:
                self.origin = (lat, lon, alt)
            lat0, lon0, alt0 = self.origin
            ned = ((lat - lat0) * EARTH_RADIUS, (lon - lon0) * EARTH_RADIUS * math.cos(lat0), alt0 - alt)
            vel = (m.vx * 1e-2, m.vy * 1e-2, m.vz * 1e-2)
            self.position(ned, vel)
            t = m.time_usec * 1e-6
            self.stamp_attitude(t, now)
            self.stamp_position(t, now)
            return True
        if name == "ATTITUDE_QUATERNION":
            self.attitude((m.q1, m.q2, m.q3, m.q4), (m.rollspeed, m.pitchspeed, m.yawspeed))
            self.stamp_attitude(m.time_boot_ms * 1e-3, now)
            return True
        if name == "LOCAL_POSITION_NED":
            if not self._lpn_seen:  # switching from the ODOMETRY fallback: rates count from here
                self._lpn_seen, self.n_pos, self.t_pos_first, self.t_pos = True, 0, math.nan, -math.inf
            self.position((m.x, m.y, m.z), (m.vx, m.vy, m.vz))
            self.stamp_position(m.time_boot_ms * 1e-3, now)
            return False
        if name == "TIMESYNC":
            if m.tc1 != 0:  # an answer to one of our requests (tc1 = 0 is the autopilot's own request)
                self.clock.answer(int(m.ts1), int(m.tc1), now)
            return False
        if name == "ODOMETRY" and not self._lpn_seen:  # fallback only: never mix two position sources
            vel = (m.vx, m.vy, m.vz)
            if m.child_frame_id == _MAV_FRAME_BODY_FRD:
                vel = rotate_frd_to_ned(tuple(m.q), vel)
            self.position((m.x, m.y, m.z), vel)
            self.stamp_position(m.time_usec * 1e-6, now)
            return False
        return False

    def update_raw(self, msg_id: int, t: tuple, now: float) -> bool:
        """Take one unpacked payload (``RawMessage.values``), in wire order: the fast path (pymavlink's unpacker
        formats in the comments)."""
        if msg_id == _HIL_SENSOR:  # <Q fff fff fff ffff I B: only its time, the simulator's lockstep tick
            ts = t[0] * 1e-6
            if ts > self.t_clock:
                self.t_clock = ts
            return False
        if msg_id == _HIL_STATE_QUATERNION:  # <Q 4f fff iii hhh HH hhh
            ts = t[0] * 1e-6
            self.take_attitude((t[1], t[2], t[3], t[4]), (t[5], t[6], t[7]), ts, now)
            lat, lon, alt = t[8] * _DEG7, t[9] * _DEG7, t[10] * 1e-3
            origin = self.origin
            if origin is None:
                self.origin = origin = (lat, lon, alt)
            lat0, lon0, alt0 = origin
            ned = ((lat - lat0) * EARTH_RADIUS, (lon - lon0) * EARTH_RADIUS * math.cos(lat0), alt0 - alt)
            self.take_position(ned, (t[11] * 1e-2, t[12] * 1e-2, t[13] * 1e-2), ts, now)
            if self.t_att > self.t_clock:
                self.t_clock = self.t_att
            return True
        if msg_id == _ATTITUDE_QUATERNION:  # <I ffff fff 4f
            self.take_attitude((t[1], t[2], t[3], t[4]), (t[5], t[6], t[7]), t[0] * 1e-3, now)
            return True
        if msg_id == _LOCAL_POSITION_NED:  # <I fff fff
            if not self._lpn_seen:  # switching from the ODOMETRY fallback: rates count from here
                self._lpn_seen, self.n_pos, self.t_pos_first, self.t_pos = True, 0, math.nan, -math.inf
            self.take_position((t[1], t[2], t[3]), (t[4], t[5], t[6]), t[0] * 1e-3, now)
            return False
        if msg_id == _TIMESYNC:  # <qq: tc1, ts1 (then the MAVLink 2 targets)
            tc1 = t[_TS_TC1]
            if tc1 != 0:  # an answer to one of our requests (tc1 = 0 is the autopilot's own request)
                self.clock.answer(int(t[_TS_TS1]), int(tc1), now)
            return False
        if msg_id == _ODOMETRY and not self._lpn_seen:  # fallback only: never mix two position sources
            i, j = _ODO_X, _ODO_VX
            vel = (t[j], t[j + 1], t[j + 2])
            if t[_ODO_CHILD] == _MAV_FRAME_BODY_FRD:
                q = _ODO_Q
                vel = rotate_frd_to_ned((t[q], t[q + 1], t[q + 2], t[q + 3]), vel)
            self.take_position((t[i], t[i + 1], t[i + 2]), vel, t[_ODO_T] * 1e-6, now)
            return False
        return False


__all__ = ["EARTH_RADIUS", "RAW_IDS", "Telemetry", "wire_index"]
