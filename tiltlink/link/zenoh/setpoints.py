"""The uORB samples of one set point over Zenoh, per output mode: the encoder's numbers (``SetpointEncoder``)
packed into PX4's set-point topics, and the ``offboard_control_mode`` that says which one PX4 should use.

Over Zenoh PX4 accepts what it refuses over MAVLink since v1.14: ``actuator_motors`` (``motors``: the prioritized
allocation's rotor thrusts), ``vehicle_torque_setpoint`` + ``vehicle_thrust_setpoint`` (``torque-thrust``,
normalized as PX4's control allocator expects for this geometry), and ``vehicle_rates_setpoint`` (``rates``).
"""

from __future__ import annotations

import math

from tiltlink.link.encoder import Commands
from tiltlink.wire.zenoh_names import ZENOH_TOPICS

SETPOINT_TOPICS = {
    "motors": ("/fmu/in/actuator_motors",),
    "torque-thrust": ("/fmu/in/vehicle_torque_setpoint", "/fmu/in/vehicle_thrust_setpoint"),
    "rates": ("/fmu/in/vehicle_rates_setpoint",),
}
OFFBOARD_CONTROL_MODE = "/fmu/in/offboard_control_mode"
_OCM = ZENOH_TOPICS[OFFBOARD_CONTROL_MODE].layout
_MOTORS = ZENOH_TOPICS["/fmu/in/actuator_motors"].layout
_THRUST = ZENOH_TOPICS["/fmu/in/vehicle_thrust_setpoint"].layout
_TORQUE = ZENOH_TOPICS["/fmu/in/vehicle_torque_setpoint"].layout
_RATES = ZENOH_TOPICS["/fmu/in/vehicle_rates_setpoint"].layout


def offboard_control_mode(output: str, ts: int) -> bytes:
    """``offboard_control_mode`` at ``ts`` [us] naming ``output`` as the control PX4 takes from us."""
    return _OCM.pack(ts, False, False, False, False, output == "rates", output == "torque-thrust", output == "motors")


def setpoint_samples(output: str, commands: Commands, ts: int) -> tuple[tuple[str, bytes], ...]:
    """(topic, CDR payload) of one set point at ``ts`` [us], in the order to publish them."""
    if output == "motors":
        control = (*commands, *(math.nan,) * (12 - len(commands)))
        return (("/fmu/in/actuator_motors", _MOTORS.pack(ts, ts, 0, *control)),)
    if output == "torque-thrust":
        # thrust first: PX4's control allocator runs when vehicle_torque_setpoint updates, with the newest
        # thrust (a lockstep SITL steps on it too)
        roll, pitch, yaw, thrust = commands
        return (
            ("/fmu/in/vehicle_thrust_setpoint", _THRUST.pack(ts, ts, 0.0, 0.0, -thrust)),
            ("/fmu/in/vehicle_torque_setpoint", _TORQUE.pack(ts, ts, roll, pitch, yaw)),
        )
    p, q, r, thrust = commands
    payload = _RATES.pack(ts, p, q, r, 0.0, 0.0, -thrust, False)
    return (("/fmu/in/vehicle_rates_setpoint", payload),)


__all__ = ["OFFBOARD_CONTROL_MODE", "SETPOINT_TOPICS", "offboard_control_mode", "setpoint_samples"]
