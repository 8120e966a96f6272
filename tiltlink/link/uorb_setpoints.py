"""The uORB samples of one set point, per output mode, for every wire that carries PX4's uORB messages (its Zenoh
bridge, its uXRCE-DDS bridge): the encoder's numbers (``SetpointEncoder``) packed into PX4's set-point topics as
CDR bodies (no encapsulation header: Zenoh puts one in front, XRCE does not), and the ``offboard_control_mode``
that says which one PX4 should use.

Over its uORB bridges PX4 accepts what it refuses over MAVLink since v1.14: ``actuator_motors`` (``motors``: the
prioritized allocation's rotor thrusts), ``vehicle_torque_setpoint`` + ``vehicle_thrust_setpoint``
(``torque-thrust``, normalized as PX4's control allocator expects for this geometry), and
``vehicle_rates_setpoint`` (``rates``).

``motors`` also sends ``vehicle_thrust_setpoint`` with the collective thrust (the *thrust hint*): in OFFBOARD with
``direct_actuator`` PX4's rate loop and allocator are off, so nothing inside PX4 publishes that topic and its land
detector reads a stale zero throttle. Without a valid distance to the ground (``EKF2_RNG_CTRL`` = 0, most
vehicles) PX4 main then declared "landing detected" at 1.83 m and disarmed a hovering vehicle in the air; with the
hint only the land detector reads it. The collective thrust is PX4's normalized one, -z in body FRD: the mean of
the rotors' relative thrusts f c^2 + (1 - f) c (f: PX4's THR_MDL_FAC, c: motor command, NaN: stopped).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from tiltlink.link.encoder import Commands
from tiltlink.wire.cdr import Layout

OFFBOARD_CONTROL_MODE = "/fmu/in/offboard_control_mode"
ACTUATOR_MOTORS = "/fmu/in/actuator_motors"
THRUST = "/fmu/in/vehicle_thrust_setpoint"
TORQUE = "/fmu/in/vehicle_torque_setpoint"
RATES = "/fmu/in/vehicle_rates_setpoint"
#: output mode -> the set-point topics it publishes, in the order they go out (the thrust first: PX4's allocator
#: runs when vehicle_torque_setpoint updates, with the newest thrust; a lockstep SITL steps on it too)
SETPOINT_TOPICS: dict[str, tuple[str, ...]] = {
    "motors": (THRUST, ACTUATOR_MOTORS),
    "torque-thrust": (THRUST, TORQUE),
    "rates": (RATES,),
}
#: every ``/fmu/in`` topic the set points may use (``offboard_control_mode`` included)
INPUT_TOPICS = (OFFBOARD_CONTROL_MODE, ACTUATOR_MOTORS, THRUST, TORQUE, RATES)


def setpoint_topics(output: str, thrust_hint: bool = True) -> tuple[str, ...]:
    """The set-point topics of ``output`` (``motors`` without ``vehicle_thrust_setpoint`` when not ``thrust_hint``)."""
    if output not in SETPOINT_TOPICS:
        raise ValueError(f"unknown output mode {output!r}; choose one of {', '.join(SETPOINT_TOPICS)}")
    topics = SETPOINT_TOPICS[output]
    return topics if thrust_hint or output != "motors" else (ACTUATOR_MOTORS,)


def collective_thrust(commands: Commands, thrust_model_factor: float) -> float:
    """PX4's normalized collective thrust [0, 1] of motor commands c_i: the mean of f c^2 + (1 - f) c."""
    if not commands:
        return 0.0
    f = thrust_model_factor
    total = 0.0
    for c in commands:
        if c > 0.0:  # NaN and <= 0: stopped
            total += f * c * c + (1.0 - f) * c
    return min(max(total / len(commands), 0.0), 1.0)


class UorbSetpoints:
    """Packs one output mode's set points with ``layouts`` (ROS topic -> the layout of the PX4 version talked to).

    ``stamp``: put the time into ``timestamp`` too (Zenoh); False sends ``timestamp`` 0, which makes PX4 stamp
    the sample with its own clock on arrival (uXRCE-DDS). ``timestamp_sample`` is always the time given (the
    telemetry's sample time the set point answers).
    """

    def __init__(
        self,
        output: str,
        layouts: Mapping[str, Layout],
        thrust_model_factor: float,
        thrust_hint: bool = True,
        stamp: bool = True,
    ) -> None:
        self.output = output
        self.topics = setpoint_topics(output, thrust_hint)
        self.thrust_model_factor = float(thrust_model_factor)
        self.stamp = stamp
        self._ocm = layouts[OFFBOARD_CONTROL_MODE]
        self._layouts = {t: layouts[t] for t in self.topics}

    def offboard_control_mode(self, ts: int) -> bytes:
        """``offboard_control_mode`` naming the output as the control PX4 takes from us. PX4 v1.14's one
        ``actuator`` flag (split into ``thrust_and_torque`` and ``direct_actuator`` in v1.15) is set for both."""
        o = self.output
        return self._ocm.encode_body({
            "timestamp": ts if self.stamp else 0,
            "body_rate": o == "rates",
            "thrust_and_torque": o == "torque-thrust",
            "direct_actuator": o == "motors",
            "actuator": o in ("torque-thrust", "motors"),
        })  # fmt: skip

    def samples(self, commands: Commands, ts: int) -> tuple[tuple[str, bytes], ...]:
        """(topic, CDR body) of one set point answering the telemetry sampled at ``ts`` [us], in sending order."""
        t0 = ts if self.stamp else 0
        lay = self._layouts
        if self.output == "motors":
            control = (*commands, *(math.nan,) * (12 - len(commands)))
            motors = (ACTUATOR_MOTORS, lay[ACTUATOR_MOTORS].pack_body(t0, ts, 0, *control))
            if THRUST not in lay:
                return (motors,)
            hint = collective_thrust(commands, self.thrust_model_factor)
            return ((THRUST, lay[THRUST].pack_body(t0, ts, 0.0, 0.0, -hint)), motors)
        if self.output == "torque-thrust":
            roll, pitch, yaw, thrust = commands
            return (
                (THRUST, lay[THRUST].pack_body(t0, ts, 0.0, 0.0, -thrust)),
                (TORQUE, lay[TORQUE].pack_body(t0, ts, roll, pitch, yaw)),
            )
        p, q, r, thrust = commands[:4]  # the safety gate's level hold: its zero rates (no attitude set point here)
        return ((RATES, lay[RATES].pack_body(t0, p, q, r, 0.0, 0.0, -thrust, False)),)


__all__ = [
    "INPUT_TOPICS",
    "OFFBOARD_CONTROL_MODE",
    "SETPOINT_TOPICS",
    "UorbSetpoints",
    "collective_thrust",
    "setpoint_topics",
]
