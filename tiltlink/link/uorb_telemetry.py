"""PX4's uORB telemetry decoded into the link-neutral ``TelemetryState`` (NED/FRD converted there), for every
wire that carries PX4's uORB messages (its Zenoh bridge, its uXRCE-DDS bridge): the links decode the bytes with
their layouts, this module reads the values.

Sources (priorities in ``tiltlink.link.uorb_sources``): ``vehicle_odometry`` (position, velocity, attitude, body
rates: the pose of PX4's estimator), ``vehicle_attitude`` when its sample is newer (PX4 publishes it twice as
often), ``vehicle_angular_velocity`` (body rates) when PX4 publishes it, ``vehicle_local_position`` (position and
velocity) when its sample is newer than the odometry's and every part of it is valid. When neither
vehicle_angular_velocity nor vehicle_odometry gave rates within ``MEASURED_RATES_FRESH_S`` of a vehicle_attitude
sample, that sample flies with rates differenced from the attitude samples (``tiltlink.link.attitude_rates``;
counted in ``n_differenced``), so a silent vehicle_odometry costs no damping. Message time is each message's
``timestamp_sample`` [us] on PX4's clock. Also kept: ``vehicle_status`` (arming, nav_state, failsafe, pre-flight
checks, system id), ``vehicle_land_detected`` and ``vehicle_command_ack`` results.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from operator import itemgetter

from tiltlink.link.attitude_rates import DifferencedRates
from tiltlink.link.state import TelemetryState
from tiltlink.link.uorb_commands import SOURCE_SYSTEM
from tiltlink.wire.cdr import Buffer, Layout
from tiltlink.wire.frames import Vec3, rotate_frd_to_ned
from tiltlink.wire.uorb import values
from tiltlink.wire.uorb.values import NAV_STATE_NAMES

_POSE_NED = 1
_VEL_NED = 1
_VEL_BODY_FRD = 3
MEASURED_RATES_FRESH_S = 0.025
"""[s] measured body rates (vehicle_angular_velocity, vehicle_odometry) older than this, by PX4's clock, give way
to differenced attitude (3 periods of odometry's 122 Hz)."""


class VehicleStatus:
    """The fields of PX4's ``vehicle_status`` the bridge needs."""

    __slots__ = ("arming_state", "failsafe", "nav_state", "pre_flight_checks_pass", "system_id", "t")

    def __init__(self) -> None:
        self.t = -math.inf  # [s] PX4 clock
        self.arming_state = 0
        self.nav_state = 0
        self.failsafe = False
        self.pre_flight_checks_pass = False
        self.system_id = 0


#: the VehicleLocalPosition fields the link reads, in `UorbTelemetry.local_position`'s order
LPOS_FIELDS = ("timestamp_sample", "xy_valid", "z_valid", "v_xy_valid", "v_z_valid", "x", "y", "z", "vx", "vy", "vz")


class UorbTelemetry(TelemetryState):
    """A ``TelemetryState`` fed by PX4's uORB messages: flat values in field order (``cdr.Layout.unpack_body``)
    for the pose messages, ``{field: value}`` dicts for the others."""

    def _init_source(self) -> None:
        """The fields uORB's messages add (``TelemetryState.__init__`` calls this last)."""
        self.status = VehicleStatus()
        self.n_status = 0  # vehicle_status messages received
        self.landed: bool | None = None
        self.acks: dict[int, int] = {}  # command -> newest result
        self._w_frd: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._t_rates = -math.inf  # sample time of the rates in use [s]
        self.differenced = DifferencedRates()  # body rates FRD from successive vehicle_attitude samples
        self.n_differenced = 0  # attitude samples taken with differenced rates
        #: (layout, the getter of `LPOS_FIELDS` from its flat values)
        self._lpos_fields: tuple[Layout | None, Callable[[tuple], tuple]] = (None, tuple)

    def take(self, topic: str, layout: Layout, data: Buffer, now: float, target_system: int, offset: int = 0) -> bool:
        """One sample of ROS topic ``topic`` whose body starts at ``offset`` of ``data``, decoded with ``layout``;
        False when it is not ours (another system's vehicle_status, an ack for another source) or not a topic
        read here. Raises CdrError for a body shorter than the layout."""
        if topic == "/fmu/out/vehicle_odometry":
            self.odometry(layout.unpack_body(data, offset), now)
        elif topic == "/fmu/out/vehicle_attitude":
            self.attitude_sample(layout.unpack_body(data, offset), now)
        elif topic == "/fmu/out/vehicle_angular_velocity":
            self.angular_velocity(layout.unpack_body(data, offset), now)
        elif topic == "/fmu/out/vehicle_local_position":
            self.local_position(layout, layout.unpack_body(data, offset), now)
        elif topic == "/fmu/out/vehicle_status":
            d = layout.decode_body(data, offset)
            if int(d["system_id"]) != target_system:
                return False
            self.vehicle_status(d)
        elif topic == "/fmu/out/vehicle_land_detected":
            self.land_detected(layout.decode_body(data, offset))
        elif topic == "/fmu/out/vehicle_command_ack":
            d = layout.decode_body(data, offset)
            if d["target_system"] not in (SOURCE_SYSTEM, 0):
                return False
            self.command_ack(d)
        else:
            return False
        return True

    def odometry(self, v: tuple, now: float) -> bool:
        """VehicleOdometry; True when it gave a new attitude sample (the control trigger)."""
        t = v[1] * 1e-6
        q = (v[6], v[7], v[8], v[9])
        vel = (v[11], v[12], v[13])
        if v[2] != _POSE_NED:
            self.reject("position", f"vehicle_odometry pose_frame {v[2]} is not NED (1)")
            return False
        if v[10] == _VEL_BODY_FRD:
            vel = rotate_frd_to_ned(q, vel)
        elif v[10] != _VEL_NED:
            self.reject("position", f"vehicle_odometry velocity_frame {v[10]} is neither NED (1) nor body FRD (3)")
            return False
        self.take_position((v[3], v[4], v[5]), vel, t, now)
        trig = False
        if t > self._t_rates:  # no newer rates from vehicle_angular_velocity
            self._w_frd, self._t_rates = (v[14], v[15], v[16]), t
        if t > self.t_att:
            self.take_attitude(q, self._w_frd, t, now)
            trig = True
        if t > self.t_clock:
            self.t_clock = t
        return trig

    def attitude_sample(self, v: tuple, now: float) -> bool:
        """VehicleAttitude (used when newer than the odometry's attitude)."""
        t = v[1] * 1e-6
        w = self._rates_for_attitude(t, v)
        if not t > self.t_att:
            return False
        self.take_attitude((v[2], v[3], v[4], v[5]), w, t, now)
        if t > self.t_clock:
            self.t_clock = t
        return True

    def _rates_for_attitude(self, t: float, v: tuple) -> Vec3:
        """The body rates [rad/s, FRD] to take with VehicleAttitude sample ``v`` at ``t`` [s]: the measured ones
        while fresh (``MEASURED_RATES_FRESH_S``), else the differenced ones (every sample feeds the differencer,
        so it is ready when the measured rates stop)."""
        d = self.differenced.update(t, (v[2], v[3], v[4], v[5]), v[10])
        if d is None or t - self._t_rates <= MEASURED_RATES_FRESH_S:
            return self._w_frd
        self.n_differenced += 1
        return d

    def angular_velocity(self, v: tuple, now: float) -> None:
        """VehicleAngularVelocity: body rates FRD, used when newer."""
        t = v[1] * 1e-6
        if t > self._t_rates:
            self._w_frd, self._t_rates = (v[2], v[3], v[4]), t
            self.rates(self._w_frd)

    def local_position(self, layout: Layout, v: tuple, now: float) -> bool:
        """VehicleLocalPosition (flat values ``v`` of ``layout``): position and velocity (NED) when newer than the
        odometry's and all valid. Read by index (`LPOS_FIELDS`, found once per layout), not as a dict of its 40-odd
        fields: it comes at 122 Hz."""
        known, fields = self._lpos_fields
        if layout is not known:
            fields = itemgetter(*layout.flat_indexes(LPOS_FIELDS))
            self._lpos_fields = (layout, fields)
        ts, xy_ok, z_ok, vxy_ok, vz_ok, x, y, z, vx, vy, vz = fields(v)
        t = ts * 1e-6
        if not (t > self.t_pos and xy_ok and z_ok and vxy_ok and vz_ok):
            return False
        self.take_position((x, y, z), (vx, vy, vz), t, now)
        if t > self.t_clock:
            self.t_clock = t
        return True

    def vehicle_status(self, d: dict) -> None:
        s = self.status
        self.n_status += 1
        s.t = d["timestamp"] * 1e-6
        s.arming_state = int(d["arming_state"])
        s.nav_state = int(d["nav_state"])
        s.failsafe = bool(d["failsafe"])
        s.pre_flight_checks_pass = bool(d["pre_flight_checks_pass"])
        s.system_id = int(d["system_id"])

    def land_detected(self, d: dict) -> None:
        self.landed = bool(d["landed"])

    def command_ack(self, d: dict) -> None:
        self.acks[int(d["command"])] = int(d["result"])


class UorbVehicleStatus:
    """The vehicle's state as both uORB links (Zenoh, XRCE-DDS) report it to the bridge, from their
    ``telemetry`` (PX4's vehicle_status and vehicle_land_detected)."""

    telemetry: UorbTelemetry

    @property
    def armed(self) -> bool:
        return self.telemetry.status.arming_state == values.ARMING_STATE_ARMED

    @property
    def offboard(self) -> bool:
        return self.telemetry.status.nav_state == values.NAV_STATE_OFFBOARD

    @property
    def status_count(self) -> int:
        """vehicle_status messages received."""
        return self.telemetry.n_status

    @property
    def airborne(self) -> bool | None:
        """Not landed by vehicle_land_detected; None before its first sample."""
        landed = self.telemetry.landed
        return None if landed is None else not landed


__all__ = ["MEASURED_RATES_FRESH_S", "NAV_STATE_NAMES", "UorbTelemetry", "UorbVehicleStatus", "VehicleStatus"]
