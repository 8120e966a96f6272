"""The uORB messages tiltlink exchanges with PX4 over Zenoh, as data (``.msg`` field order; see cdr.py).

Layouts as PX4 main (about v1.17) serializes them (offsets and sizes in ../shared/notes/px4-zenoh.md; the size of
each body is checked in the tests). Only the leading fields matter to a reader: bodies are read from the front.
"""

from __future__ import annotations

from tiltlink.link.zenoh.cdr import MessageType

OFFBOARD_CONTROL_MODE = MessageType(
    "OffboardControlMode",
    (
        ("timestamp", "u64", 1),
        ("position", "bool", 1),
        ("velocity", "bool", 1),
        ("acceleration", "bool", 1),
        ("attitude", "bool", 1),
        ("body_rate", "bool", 1),
        ("thrust_and_torque", "bool", 1),
        ("direct_actuator", "bool", 1),
    ),
)
ACTUATOR_MOTORS = MessageType(
    "ActuatorMotors",
    (("timestamp", "u64", 1), ("timestamp_sample", "u64", 1), ("reversible_flags", "u16", 1), ("control", "f32", 12)),
)
VEHICLE_THRUST_SETPOINT = MessageType(
    "VehicleThrustSetpoint", (("timestamp", "u64", 1), ("timestamp_sample", "u64", 1), ("xyz", "f32", 3))
)
VEHICLE_TORQUE_SETPOINT = MessageType(
    "VehicleTorqueSetpoint", (("timestamp", "u64", 1), ("timestamp_sample", "u64", 1), ("xyz", "f32", 3))
)
VEHICLE_RATES_SETPOINT = MessageType(
    "VehicleRatesSetpoint",
    (
        ("timestamp", "u64", 1),
        ("roll", "f32", 1),
        ("pitch", "f32", 1),
        ("yaw", "f32", 1),
        ("thrust_body", "f32", 3),
        ("reset_integral", "bool", 1),
    ),
)
VEHICLE_COMMAND = MessageType(
    "VehicleCommand",
    (
        ("timestamp", "u64", 1),
        ("param1", "f32", 1),
        ("param2", "f32", 1),
        ("param3", "f32", 1),
        ("param4", "f32", 1),
        ("param5", "f64", 1),
        ("param6", "f64", 1),
        ("param7", "f32", 1),
        ("command", "u32", 1),
        ("target_system", "u8", 1),
        ("target_component", "u8", 1),
        ("source_system", "u8", 1),
        ("source_component", "u16", 1),
        ("confirmation", "u8", 1),
        ("from_external", "bool", 1),
    ),
)
VEHICLE_COMMAND_ACK = MessageType(
    "VehicleCommandAck",
    (
        ("timestamp", "u64", 1),
        ("command", "u32", 1),
        ("result", "u8", 1),
        ("result_param1", "u8", 1),
        ("result_param2", "i32", 1),
        ("target_system", "u8", 1),
        ("target_component", "u16", 1),
        ("from_external", "bool", 1),
    ),
)
VEHICLE_ODOMETRY = MessageType(
    "VehicleOdometry",
    (
        ("timestamp", "u64", 1),
        ("timestamp_sample", "u64", 1),
        ("pose_frame", "u8", 1),
        ("position", "f32", 3),
        ("q", "f32", 4),
        ("velocity_frame", "u8", 1),
        ("velocity", "f32", 3),
        ("angular_velocity", "f32", 3),
        ("position_variance", "f32", 3),
        ("orientation_variance", "f32", 3),
        ("velocity_variance", "f32", 3),
        ("reset_counter", "u8", 1),
        ("quality", "i8", 1),
    ),
)
VEHICLE_ATTITUDE = MessageType(
    "VehicleAttitude",
    (
        ("timestamp", "u64", 1),
        ("timestamp_sample", "u64", 1),
        ("q", "f32", 4),
        ("delta_q_reset", "f32", 4),
        ("quat_reset_counter", "u8", 1),
    ),
)
VEHICLE_ANGULAR_VELOCITY = MessageType(
    "VehicleAngularVelocity",
    (("timestamp", "u64", 1), ("timestamp_sample", "u64", 1), ("xyz", "f32", 3), ("xyz_derivative", "f32", 3)),
)
_STATUS_FLAGS = (
    "safety_button_available",
    "safety_off",
    "power_input_valid",
    "usb_connected",
    "open_drone_id_system_present",
    "open_drone_id_system_healthy",
    "parachute_system_present",
    "parachute_system_healthy",
    "traffic_avoidance_system_present",
    "rc_calibration_in_progress",
    "calibration_enabled",
)
VEHICLE_STATUS = MessageType(
    "VehicleStatus",
    (
        ("timestamp", "u64", 1),
        ("armed_time", "u64", 1),
        ("takeoff_time", "u64", 1),
        ("arming_state", "u8", 1),
        ("latest_arming_reason", "u8", 1),
        ("latest_disarming_reason", "u8", 1),
        ("nav_state_timestamp", "u64", 1),
        ("nav_state_user_intention", "u8", 1),
        ("nav_state", "u8", 1),
        ("executor_in_charge", "u8", 1),
        ("nav_state_display", "u8", 1),
        ("valid_nav_states_mask", "u32", 1),
        ("can_set_nav_states_mask", "u32", 1),
        ("failure_detector_status", "u16", 1),
        ("hil_state", "u8", 1),
        ("vehicle_type", "u8", 1),
        ("failsafe", "bool", 1),
        ("failsafe_and_user_took_over", "bool", 1),
        ("failsafe_defer_state", "u8", 1),
        ("gcs_connection_lost", "bool", 1),
        ("gcs_connection_lost_counter", "u8", 1),
        ("high_latency_data_link_lost", "bool", 1),
        ("is_vtol", "bool", 1),
        ("is_vtol_tailsitter", "bool", 1),
        ("in_transition_mode", "bool", 1),
        ("in_transition_to_fw", "bool", 1),
        ("system_type", "u8", 1),
        ("system_id", "u8", 1),
        ("component_id", "u8", 1),
        *((name, "bool", 1) for name in _STATUS_FLAGS),
        ("pre_flight_checks_pass", "bool", 1),
    ),
)
VEHICLE_LAND_DETECTED = MessageType(
    "VehicleLandDetected",
    (
        ("timestamp", "u64", 1),
        ("freefall", "bool", 1),
        ("ground_contact", "bool", 1),
        ("maybe_landed", "bool", 1),
        ("landed", "bool", 1),
    ),  # read from the front: later PX4 versions add more flags after these
)

# vehicle_status values
ARMING_STATE_DISARMED = 1
ARMING_STATE_ARMED = 2
NAV_STATE_AUTO_LOITER = 4
NAV_STATE_AUTO_RTL = 5
NAV_STATE_OFFBOARD = 14
NAV_STATE_AUTO_LAND = 18
#: vehicle_command ids (MAVLink's MAV_CMD numbering)
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
#: vehicle_command_ack results (MAVLink's MAV_RESULT numbering)
RESULT_NAMES = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}

#: topic -> message type: what PX4 publishes (out) and subscribes (in) that tiltlink uses
OUT_TOPICS = {
    "/fmu/out/vehicle_odometry": VEHICLE_ODOMETRY,
    "/fmu/out/vehicle_attitude": VEHICLE_ATTITUDE,
    "/fmu/out/vehicle_angular_velocity": VEHICLE_ANGULAR_VELOCITY,
    "/fmu/out/vehicle_status": VEHICLE_STATUS,
    "/fmu/out/vehicle_land_detected": VEHICLE_LAND_DETECTED,
    "/fmu/out/vehicle_command_ack": VEHICLE_COMMAND_ACK,
}
IN_TOPICS = {
    "/fmu/in/offboard_control_mode": OFFBOARD_CONTROL_MODE,
    "/fmu/in/actuator_motors": ACTUATOR_MOTORS,
    "/fmu/in/vehicle_thrust_setpoint": VEHICLE_THRUST_SETPOINT,
    "/fmu/in/vehicle_torque_setpoint": VEHICLE_TORQUE_SETPOINT,
    "/fmu/in/vehicle_rates_setpoint": VEHICLE_RATES_SETPOINT,
    "/fmu/in/vehicle_command": VEHICLE_COMMAND,
}
#: published by PX4 only when added to its topic list (vehicle_odometry carries the body rates otherwise)
OPTIONAL_TOPICS = frozenset(("/fmu/out/vehicle_angular_velocity", "/fmu/out/vehicle_attitude"))

__all__ = [name for name in dir() if name.isupper() and not name.startswith("_")]
