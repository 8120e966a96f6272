"""The PX4 uORB messages the SITL exchanges over Zenoh: their layouts (the fields of PX4's ``msg/*.msg``, as
PX4 main about v1.17-dev sends them: ../shared/notes/px4-zenoh.md) and the topics with PX4's RIHS01 type hashes.

Constants of the .msg files are not serialized and are left out here; the values the SITL uses are named below.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.zenoh.cdr import Layout

__all__ = [
    "ACTUATOR_MOTORS",
    "ARMING_STATE_ARMED",
    "ARMING_STATE_DISARMED",
    "INPUTS",
    "LAYOUTS",
    "MODE_COMPLETED",
    "NAV_STATE",
    "OFFBOARD_CONTROL_MODE",
    "OUTPUTS",
    "TOPICS",
    "VEHICLE_ANGULAR_VELOCITY",
    "VEHICLE_ATTITUDE",
    "VEHICLE_COMMAND",
    "VEHICLE_COMMAND_ACK",
    "VEHICLE_LAND_DETECTED",
    "VEHICLE_ODOMETRY",
    "VEHICLE_RATES_SETPOINT",
    "VEHICLE_STATUS",
    "VEHICLE_THRUST_SETPOINT",
    "VEHICLE_TORQUE_SETPOINT",
    "Topic",
]

OFFBOARD_CONTROL_MODE = Layout(
    "OffboardControlMode",
    """
    uint64 timestamp
    bool position
    bool velocity
    bool acceleration
    bool attitude
    bool body_rate
    bool thrust_and_torque
    bool direct_actuator
    """,
)
ACTUATOR_MOTORS = Layout(
    "ActuatorMotors",
    """
    uint64 timestamp
    uint64 timestamp_sample
    uint16 reversible_flags     # bitset: motor i reversible ([-1, 1]), else [0, 1]
    float32[12] control         # NaN = stopped
    """,
)
_THREE_AXES = """
    uint64 timestamp
    uint64 timestamp_sample
    float32[3] xyz              # body FRD, normalized
"""
VEHICLE_THRUST_SETPOINT = Layout("VehicleThrustSetpoint", _THREE_AXES)
VEHICLE_TORQUE_SETPOINT = Layout("VehicleTorqueSetpoint", _THREE_AXES)
VEHICLE_RATES_SETPOINT = Layout(
    "VehicleRatesSetpoint",
    """
    uint64 timestamp
    float32 roll                # [rad/s] body FRD
    float32 pitch
    float32 yaw
    float32[3] thrust_body      # normalized, FRD: a multicopter's z is minus the throttle
    bool reset_integral
    """,
)
VEHICLE_COMMAND = Layout(
    "VehicleCommand",
    """
    uint64 timestamp
    float32 param1
    float32 param2
    float32 param3
    float32 param4
    float64 param5
    float64 param6
    float32 param7
    uint32 command
    uint8 target_system
    uint8 target_component
    uint8 source_system
    uint16 source_component
    uint8 confirmation
    bool from_external
    """,
)
VEHICLE_COMMAND_ACK = Layout(
    "VehicleCommandAck",
    """
    uint64 timestamp
    uint32 command
    uint8 result                # MAV_RESULT numbering
    uint8 result_param1
    int32 result_param2
    uint8 target_system
    uint16 target_component
    bool from_external
    """,
)
VEHICLE_ODOMETRY = Layout(
    "VehicleOdometry",
    """
    uint64 timestamp
    uint64 timestamp_sample
    uint8 pose_frame            # 1 NED
    float32[3] position         # [m]
    float32[4] q                # (w, x, y, z) body FRD -> pose frame
    uint8 velocity_frame        # 1 NED
    float32[3] velocity         # [m/s]
    float32[3] angular_velocity # [rad/s] body FRD
    float32[3] position_variance
    float32[3] orientation_variance
    float32[3] velocity_variance
    uint8 reset_counter
    int8 quality
    """,
)
VEHICLE_ATTITUDE = Layout(
    "VehicleAttitude",
    """
    uint64 timestamp
    uint64 timestamp_sample
    float32[4] q                # (w, x, y, z) body FRD -> NED
    float32[4] delta_q_reset
    uint8 quat_reset_counter
    """,
)
VEHICLE_ANGULAR_VELOCITY = Layout(
    "VehicleAngularVelocity",
    """
    uint64 timestamp
    uint64 timestamp_sample
    float32[3] xyz              # [rad/s] body FRD
    float32[3] xyz_derivative   # [rad/s^2]
    """,
)
VEHICLE_STATUS = Layout(
    "VehicleStatus",
    """
    uint64 timestamp
    uint64 armed_time
    uint64 takeoff_time
    uint8 arming_state
    uint8 latest_arming_reason
    uint8 latest_disarming_reason
    uint64 nav_state_timestamp
    uint8 nav_state_user_intention
    uint8 nav_state
    uint8 executor_in_charge
    uint8 nav_state_display
    uint32 valid_nav_states_mask
    uint32 can_set_nav_states_mask
    uint16 failure_detector_status
    uint8 hil_state
    uint8 vehicle_type
    bool failsafe
    bool failsafe_and_user_took_over
    uint8 failsafe_defer_state
    bool gcs_connection_lost
    uint8 gcs_connection_lost_counter
    bool high_latency_data_link_lost
    bool is_vtol
    bool is_vtol_tailsitter
    bool in_transition_mode
    bool in_transition_to_fw
    uint8 system_type
    uint8 system_id
    uint8 component_id
    bool safety_button_available
    bool safety_off
    bool power_input_valid
    bool usb_connected
    bool open_drone_id_system_present
    bool open_drone_id_system_healthy
    bool parachute_system_present
    bool parachute_system_healthy
    bool traffic_avoidance_system_present
    bool rc_calibration_in_progress
    bool calibration_enabled
    bool pre_flight_checks_pass
    """,
)
VEHICLE_LAND_DETECTED = Layout(
    "VehicleLandDetected",
    """
    uint64 timestamp
    bool freefall
    bool ground_contact
    bool maybe_landed
    bool landed
    bool in_ground_effect
    bool in_descend
    bool has_low_throttle
    bool vertical_movement
    bool horizontal_movement
    bool rotational_movement
    bool close_to_ground_or_skipped_check
    bool at_rest
    """,
)
MODE_COMPLETED = Layout(
    "ModeCompleted",
    """
    uint64 timestamp
    uint8 result
    uint8 nav_state
    """,
)
LAYOUTS: dict[str, Layout] = {
    layout.name: layout
    for layout in (
        OFFBOARD_CONTROL_MODE, ACTUATOR_MOTORS, VEHICLE_THRUST_SETPOINT, VEHICLE_TORQUE_SETPOINT,
        VEHICLE_RATES_SETPOINT, VEHICLE_COMMAND, VEHICLE_COMMAND_ACK, VEHICLE_ODOMETRY, VEHICLE_ATTITUDE,
        VEHICLE_ANGULAR_VELOCITY, VEHICLE_STATUS, VEHICLE_LAND_DETECTED, MODE_COMPLETED,
    )
}  # fmt: skip
"""Type name -> layout, for every message this package knows."""

# VehicleStatus values
ARMING_STATE_DISARMED, ARMING_STATE_ARMED = 1, 2
NAV_STATE = {"POSCTL": 2, "AUTO.LOITER": 4, "AUTO.RTL": 5, "OFFBOARD": 14, "AUTO.LAND": 18}
"""nav_state of the modes this SITL flies (NAVIGATION_STATE_*)."""


@dataclass(frozen=True)
class Topic:
    """One bridged uORB topic: its ROS name, message layout, PX4's RIHS01 type hash, and direction."""

    name: str
    """ROS topic name with the leading slash, e.g. ``/fmu/out/vehicle_odometry``."""
    layout: Layout
    type_hash: str
    """64 hex digits (RIHS01) as in PX4's key expressions."""
    direction: str
    """"out" (the autopilot publishes) or "in" (it subscribes)."""

    @property
    def type_name(self) -> str:
        """The message type, e.g. ``VehicleOdometry``."""
        return self.layout.name


def _topic(name: str, layout: Layout, type_hash: str) -> Topic:
    direction = name.split("/")[2]
    assert direction in ("in", "out") and len(type_hash) == 64
    return Topic(name, layout, type_hash, direction)


TOPICS: dict[str, Topic] = {
    t.name: t
    for t in (
        _topic("/fmu/in/offboard_control_mode", OFFBOARD_CONTROL_MODE,
               "e87463f252f320d2f197d1feadd643b8645e5ef53a2b158dccfdf11372e00f9f"),
        _topic("/fmu/in/actuator_motors", ACTUATOR_MOTORS,
               "78573ab1d26b08f3f494a16476cc896af5f8dceb64f6f723b4a2533ff2fbd321"),
        _topic("/fmu/in/vehicle_thrust_setpoint", VEHICLE_THRUST_SETPOINT,
               "5b8b4a61e95ed82423c5fc0f84ecf29f9826a133865b9ffffa1be73977bff738"),
        _topic("/fmu/in/vehicle_torque_setpoint", VEHICLE_TORQUE_SETPOINT,
               "d7b656099f58e33581992e4935818baf4ae9d7b0b2d28e03e9a67a21c8e1cb0e"),
        _topic("/fmu/in/vehicle_rates_setpoint", VEHICLE_RATES_SETPOINT,
               "dd5600094f522966ef850e22847b52fa6addb66795b4631c69a2ce0a8efe4063"),
        _topic("/fmu/in/vehicle_command", VEHICLE_COMMAND,
               "1f0ab537807e2e20e04826633ea2c52e5431bea8eb0187152ff23bd07f1dd30b"),
        _topic("/fmu/out/vehicle_command_ack", VEHICLE_COMMAND_ACK,
               "36038d69f9db90980fb8fe154f27f22dffed0c35e530b32413cf0456aa8a29e2"),
        _topic("/fmu/out/vehicle_odometry", VEHICLE_ODOMETRY,
               "4295b96ad312084aa35c84bdcec65ba2f57eb4f6a293d57d52d95acbe99ff817"),
        _topic("/fmu/out/vehicle_attitude", VEHICLE_ATTITUDE,
               "9af74ac6c01335f3a8612e3579d4eaa89a9d81550d933ed057f5d6252dc7e50c"),
        _topic("/fmu/out/vehicle_angular_velocity", VEHICLE_ANGULAR_VELOCITY,
               "a9085b1ed1b428c4e7a6c7f5564f3c0b026de1c5791c3362dd1982092a7699da"),
        _topic("/fmu/out/vehicle_status", VEHICLE_STATUS,
               "b98c704379561e2bfa2a83902bea00bb14357240659617df3a8be1e209747e97"),
        _topic("/fmu/out/vehicle_land_detected", VEHICLE_LAND_DETECTED,
               "ced22fc1699e2a3746a1fa86aa4b5463b42f5b9c97e7913063365a04d8324901"),
    )
}  # fmt: skip
"""ROS topic name -> topic, for every topic the SITL may bridge."""
INPUTS = tuple(t for t in TOPICS.values() if t.direction == "in")
"""What the SITL subscribes to, as PX4 does (set points, offboard_control_mode, vehicle_command)."""
OUTPUTS = tuple(t for t in TOPICS.values() if t.direction == "out")
"""Everything the SITL can publish (vehicle_angular_velocity only when asked: not in PX4's default list)."""
