"""The MAVLink messages of each output mode: ``OutputEncoder`` is the shared ``SetpointEncoder``
(``tiltlink.link.encoder``: the normalizations) plus the packing of its numbers.

``motors``: HIL_ACTUATOR_CONTROLS to a simulator (channel order = config rotor order; lockstep flag).
``torque-thrust``: SET_ACTUATOR_CONTROL_TARGET group 0 (PX4 <= v1.13). ``rates``: SET_ATTITUDE_TARGET with type_mask
128, ignore the attitude (PX4 v1.14+); the safety gate's level hold (8 numbers, ``SetpointEncoder.hold``) goes as
SET_ATTITUDE_TARGET with the attitude and thrust, body rates ignored (type_mask 7), which PX4 v1.14+ tracks in
OFFBOARD with its own attitude loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from tiltlink.control.geometry import Geometry
from tiltlink.link.encoder import MODES, SetpointEncoder
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.mavlink_framing import FramePacker

#: SET_ATTITUDE_TARGET type_mask: use body rates and thrust, ignore the attitude quaternion.
ATTITUDE_TARGET_RATES_THRUST = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE  # 128
#: SET_ATTITUDE_TARGET type_mask: use the attitude quaternion and thrust, ignore the body rates (1 | 2 | 4).
ATTITUDE_TARGET_ATTITUDE_THRUST = (
    mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
    | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
)
#: HIL_ACTUATOR_CONTROLS mode: MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.
HIL_MODE_ARMED = 129
HIL_MODE_DISARMED = 1
#: HIL_ACTUATOR_CONTROLS flags bit 0: lockstep.
HIL_FLAG_LOCKSTEP = 1
_ZEROS16 = (0.0,) * 16


class OutputEncoder(SetpointEncoder):
    """A ``SetpointEncoder`` that also packs its commands into the MAVLink message of its output mode:
    ``wire(commands, t_us, armed)`` -> the payload in wire order for ``packer``; ``message(...)`` -> the pymavlink
    message (same bytes).
    """

    def __init__(
        self,
        mode: str,
        geometry: Geometry,
        target_system: int = 1,
        target_component: int = 1,
        max_rate: float = 30.0,
        lockstep: bool = True,
    ) -> None:
        super().__init__(mode, geometry, max_rate)
        self.target_system = int(target_system)
        self.target_component = int(target_component)
        self.hil_flags = HIL_FLAG_LOCKSTEP if lockstep else 0
        self._hil_pad = (0.0,) * (16 - self.n)
        self._act_pad = (0.0,) * 4
        msg_id = {
            "motors": mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS,
            "torque-thrust": mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
            "rates": mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
        }[mode]
        self.packer = FramePacker(msg_id)

    def wire(self, commands: Sequence[float], time_usec: int, armed: bool = True) -> tuple:
        """The payload of ``message(...)`` in wire order, for ``self.packer`` (the fast path; same bytes)."""
        if self.mode == "motors":
            controls = tuple(commands) + self._hil_pad if armed else _ZEROS16
            return (time_usec, self.hil_flags, *controls, HIL_MODE_ARMED if armed else HIL_MODE_DISARMED)
        if self.mode == "torque-thrust":
            return (time_usec, *commands, *self._act_pad, 0, self.target_system, self.target_component)
        if len(commands) > 4:  # the level hold: attitude + thrust
            p, q, r, thrust, qw, qx, qy, qz = commands
            return (
                (time_usec // 1000) & 0xFFFFFFFF,
                qw, qx, qy, qz,
                p, q, r, thrust,
                self.target_system, self.target_component, ATTITUDE_TARGET_ATTITUDE_THRUST,
            )  # fmt: skip
        p, q, r, thrust = commands
        return (
            (time_usec // 1000) & 0xFFFFFFFF,
            1.0, 0.0, 0.0, 0.0,
            p, q, r, thrust,
            self.target_system, self.target_component, ATTITUDE_TARGET_RATES_THRUST,
        )  # fmt: skip

    def message(self, commands: Sequence[float], time_usec: int, armed: bool = True) -> Any:
        """The MAVLink message carrying ``commands``."""
        if self.mode == "motors":
            controls = tuple(commands) + self._hil_pad if armed else (0.0,) * 16
            return mavlink.MAVLink_hil_actuator_controls_message(
                time_usec, controls, HIL_MODE_ARMED if armed else HIL_MODE_DISARMED, self.hil_flags
            )
        if self.mode == "torque-thrust":
            return mavlink.MAVLink_set_actuator_control_target_message(
                time_usec, 0, self.target_system, self.target_component, tuple(commands) + self._act_pad
            )
        p, q, r, thrust = commands[:4]
        attitude = len(commands) > 4  # the level hold
        return mavlink.MAVLink_set_attitude_target_message(
            (time_usec // 1000) & 0xFFFFFFFF,
            self.target_system,
            self.target_component,
            ATTITUDE_TARGET_ATTITUDE_THRUST if attitude else ATTITUDE_TARGET_RATES_THRUST,
            tuple(commands[4:8]) if attitude else (1.0, 0.0, 0.0, 0.0),
            p,
            q,
            r,
            thrust,
        )


__all__ = [
    "ATTITUDE_TARGET_ATTITUDE_THRUST",
    "ATTITUDE_TARGET_RATES_THRUST",
    "HIL_MODE_ARMED",
    "HIL_MODE_DISARMED",
    "MODES",
    "OutputEncoder",
]
