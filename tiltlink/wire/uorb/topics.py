"""The bridged uORB topics tiltlink and the SITL exchange with PX4, by ROS name, with their message types."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "BRIDGED_TOPICS",
    "OPTIONAL_TOPICS",
    "OTHER_TOPICS",
    "SETPOINT_TOPICS",
    "TELEMETRY_TOPICS",
    "TOPICS",
    "Topic",
]


@dataclass(frozen=True)
class Topic:
    """One bridged topic: its ROS name (no ``_vN``) and message type (the type is not always the topic)."""

    name: str
    """``/fmu/out/vehicle_odometry``."""
    message: str
    """``VehicleOdometry``: the key into :mod:`tiltlink.wire.uorb`'s layouts."""

    @property
    def direction(self) -> str:
        """``out`` (PX4 publishes) or ``in`` (PX4 subscribes)."""
        return self.name.split("/")[2]

    @property
    def base(self) -> str:
        """The last segment, e.g. ``vehicle_odometry``."""
        return self.name.rsplit("/", 1)[1]


TELEMETRY_TOPICS: tuple[Topic, ...] = (
    Topic("/fmu/out/vehicle_odometry", "VehicleOdometry"),
    Topic("/fmu/out/vehicle_attitude", "VehicleAttitude"),
    Topic("/fmu/out/vehicle_angular_velocity", "VehicleAngularVelocity"),
    Topic("/fmu/out/vehicle_local_position", "VehicleLocalPosition"),
    Topic("/fmu/out/vehicle_status", "VehicleStatus"),
    Topic("/fmu/out/vehicle_land_detected", "VehicleLandDetected"),
    Topic("/fmu/out/vehicle_command_ack", "VehicleCommandAck"),
)
"""What PX4 publishes that tiltlink reads."""
SETPOINT_TOPICS: tuple[Topic, ...] = (
    Topic("/fmu/in/offboard_control_mode", "OffboardControlMode"),
    Topic("/fmu/in/actuator_motors", "ActuatorMotors"),
    Topic("/fmu/in/vehicle_thrust_setpoint", "VehicleThrustSetpoint"),
    Topic("/fmu/in/vehicle_torque_setpoint", "VehicleTorqueSetpoint"),
    Topic("/fmu/in/vehicle_rates_setpoint", "VehicleRatesSetpoint"),
    Topic("/fmu/in/vehicle_command", "VehicleCommand"),
)
"""What PX4 subscribes to that tiltlink sends."""
OTHER_TOPICS: tuple[Topic, ...] = (
    Topic("/fmu/out/sensor_combined", "SensorCombined"),
    Topic("/fmu/out/battery_status", "BatteryStatus"),
    Topic("/fmu/out/vehicle_global_position", "VehicleGlobalPosition"),
    Topic("/fmu/out/vehicle_gps_position", "SensorGps"),
    Topic("/fmu/out/vehicle_control_mode", "VehicleControlMode"),
    Topic("/fmu/out/mode_completed", "ModeCompleted"),
    Topic("/fmu/in/mode_completed", "ModeCompleted"),
)
"""In PX4's default topic lists, neither read nor sent by tiltlink: the SITL offers them for other clients
(px4_ros_com-style nodes) and sends them to an agent as PX4 does; the Zenoh role bridges those whose type hash
is known (``tiltlink.wire.zenoh_names``). Both mode_completed topics are the one uORB topic ``mode_completed``:
PX4 publishes its modes' completions on /fmu/out and takes an external mode's on /fmu/in, so what comes in goes
out again."""
TOPICS: dict[str, Topic] = {t.name: t for t in TELEMETRY_TOPICS + SETPOINT_TOPICS}
"""ROS name -> topic, for what tiltlink reads or sends."""
BRIDGED_TOPICS: dict[str, Topic] = {t.name: t for t in TELEMETRY_TOPICS + SETPOINT_TOPICS + OTHER_TOPICS}
"""ROS name -> topic, for everything the SITL's roles may bridge (``TOPICS`` and ``OTHER_TOPICS``)."""
OPTIONAL_TOPICS = frozenset(("/fmu/out/vehicle_angular_velocity", "/fmu/out/vehicle_attitude"))
"""Published by PX4 only when added to its topic list (vehicle_odometry carries the body rates otherwise)."""
