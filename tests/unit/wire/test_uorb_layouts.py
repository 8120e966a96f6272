"""PX4's uORB layouts per PX4 version (tiltlink.wire.uorb) and the _vN naming rules.

The body sizes below were computed from the .msg texts of PX4/px4_msgs (tags v1.14.0, v1.15.4, v1.16.2,
v1.17.0; main at 81c519a, March 2026) with C's natural alignment (struct's native mode, which XCDR1 matches
when counted from the body start), independently of tiltlink.wire.cdr. The offsets are the ones observed on
PX4 main's Zenoh bridge. Bodies PX4 sent and accepted are in tests/unit/wire/test_uorb_golden.py.
"""

from __future__ import annotations

import pytest

from tiltlink.wire import uorb
from tiltlink.wire.uorb.names import (
    DdsTopicName,
    dds_topic_name,
    parse_dds_topic_name,
    split_versioned_name,
    versioned_name,
)
from tiltlink.wire.uorb.topics import TOPICS

SIZES = {  # [bytes] v1.14, v1.15, v1.16, v1.17, main
    "ActuatorMotors": (68, 68, 68, 68, 68),
    "BatteryStatus": (176, 176, 180, 176, 176),
    "ModeCompleted": (10, 10, 10, 10, 10),
    "OffboardControlMode": (14, 15, 15, 15, 15),
    "SensorCombined": (48, 48, 48, 48, 48),
    "SensorGps": (141, 159, 159, 163, 163),
    "VehicleAngularVelocity": (40, 40, 40, 40, 40),
    "VehicleAttitude": (49, 49, 49, 49, 49),
    "VehicleCommand": (54, 56, 56, 56, 56),
    "VehicleCommandAck": (23, 25, 25, 25, 25),
    "VehicleControlMode": (21, 23, 23, 23, 23),
    "VehicleGlobalPosition": (62, 62, 70, 70, 70),
    "VehicleLandDetected": (20, 20, 20, 20, 20),
    "VehicleLocalPosition": (184, 200, 216, 216, 216),
    "VehicleOdometry": (114, 114, 114, 114, 114),
    "VehicleRatesSetpoint": (33, 33, 33, 33, 33),
    "VehicleStatus": (71, 82, 80, 80, 81),
    "VehicleThrustSetpoint": (28, 28, 28, 28, 28),
    "VehicleTorqueSetpoint": (28, 28, 28, 28, 28),
}
VERSIONS = {  # MESSAGE_VERSION per PX4 version, where not 0 (the _vN of the uXRCE-DDS name)
    "VehicleStatus": {"v1.16": 1, "v1.17": 1, "main": 2},
    "VehicleLocalPosition": {"v1.17": 1, "main": 1},
    "VehicleCommandAck": {"main": 1},
    "BatteryStatus": {"v1.17": 1, "main": 1},
}
OFFSETS_MAIN = {
    "OffboardControlMode": {"timestamp": 0, "position": 8, "body_rate": 12, "thrust_and_torque": 13,
                            "direct_actuator": 14},
    "ActuatorMotors": {"timestamp_sample": 8, "reversible_flags": 16, "control": 20},
    "VehicleThrustSetpoint": {"timestamp_sample": 8, "xyz": 16},
    "VehicleCommand": {"param1": 8, "param4": 20, "param5": 24, "param6": 32, "param7": 40, "command": 44,
                       "target_system": 48, "target_component": 49, "source_system": 50, "source_component": 52,
                       "confirmation": 54, "from_external": 55},
    "VehicleCommandAck": {"command": 8, "result": 12, "result_param1": 13, "result_param2": 16,
                          "target_system": 20, "target_component": 22, "from_external": 24},
    "VehicleOdometry": {"pose_frame": 16, "position": 20, "q": 32, "velocity_frame": 48, "velocity": 52,
                        "angular_velocity": 64, "position_variance": 76, "orientation_variance": 88,
                        "velocity_variance": 100, "reset_counter": 112, "quality": 113},
    "VehicleAttitude": {"q": 16, "delta_q_reset": 32, "quat_reset_counter": 48},
    "VehicleAngularVelocity": {"xyz": 16, "xyz_derivative": 28},
    "VehicleStatus": {"arming_state": 24, "latest_disarming_reason": 26, "nav_state_timestamp": 32,
                      "nav_state_user_intention": 40, "nav_state": 41, "executor_in_charge": 42,
                      "nav_state_display": 43, "valid_nav_states_mask": 44, "can_set_nav_states_mask": 48,
                      "failure_detector_status": 52, "hil_state": 54, "vehicle_type": 55, "failsafe": 56,
                      "failsafe_defer_state": 58, "gcs_connection_lost_counter": 60, "in_transition_to_fw": 65,
                      "system_type": 66, "system_id": 67, "component_id": 68, "safety_button_available": 69,
                      "calibration_enabled": 79, "pre_flight_checks_pass": 80},
    "VehicleLandDetected": {"freefall": 8, "ground_contact": 9, "maybe_landed": 10, "landed": 11},
    "ModeCompleted": {"result": 8, "nav_state": 9},
}  # fmt: skip


def test_every_message_and_version_is_carried() -> None:
    assert set(uorb.MESSAGES) == set(SIZES)
    assert uorb.PX4_VERSIONS == ("v1.14", "v1.15", "v1.16", "v1.17", "main")
    assert {t.message for t in TOPICS.values()} <= set(uorb.MESSAGES)
    for name in uorb.MESSAGES:  # every PX4 version in exactly one revision
        listed = [p for rev in uorb.revisions(name) for p in rev.px4]
        assert sorted(listed) == sorted(uorb.PX4_VERSIONS), name


@pytest.mark.parametrize("name", sorted(SIZES))
def test_body_sizes_per_version_are_the_msg_texts(name: str) -> None:
    assert tuple(uorb.layout(name, v).size for v in uorb.PX4_VERSIONS) == SIZES[name]


@pytest.mark.parametrize("name", sorted(SIZES))
def test_message_versions_per_px4_version(name: str) -> None:
    for px4 in uorb.PX4_VERSIONS:
        assert uorb.message_version(name, px4) == VERSIONS.get(name, {}).get(px4, 0), px4


@pytest.mark.parametrize("name", sorted(OFFSETS_MAIN))
def test_offsets_in_main_are_the_ones_px4_sent(name: str) -> None:
    layout = uorb.layout(name, "main")
    for field, offset in OFFSETS_MAIN[name].items():
        assert layout.offsets[field] == offset, field


def test_what_changed_between_versions() -> None:
    ocm14, ocm15 = (uorb.layout("OffboardControlMode", v) for v in ("v1.14", "v1.15"))
    assert "actuator" in ocm14.names and {"thrust_and_torque", "direct_actuator"} <= set(ocm15.names)
    cmd14, cmd15 = (uorb.layout("VehicleCommand", v) for v in ("v1.14", "v1.15"))
    assert cmd14.fields[-3].type == "uint8" and cmd15.fields[-3].type == "uint16"  # source_component
    ack14, ack15 = (uorb.layout("VehicleCommandAck", v) for v in ("v1.14", "v1.15"))
    assert ack14.offsets["from_external"] == 22 and ack15.offsets["from_external"] == 24
    status = {v: uorb.layout("VehicleStatus", v) for v in uorb.PX4_VERSIONS}
    assert all(s.offsets["arming_state"] == 24 and s.offsets["nav_state"] == 41 for s in status.values())
    # v1.14 has neither executor_in_charge nor the nav-state masks; main's nav_state_display fits in a pad
    assert [status[v].offsets["system_id"] for v in uorb.PX4_VERSIONS] == [56, 67, 67, 67, 67]
    assert [status[v].offsets["pre_flight_checks_pass"] for v in uorb.PX4_VERSIONS] == [70, 81, 79, 79, 80]


def test_a_versioned_topic_name_picks_the_layout() -> None:
    assert uorb.layout_for_version("VehicleStatus", 2) == uorb.layout("VehicleStatus", "main")
    assert uorb.layout_for_version("VehicleStatus", 1) == uorb.layout("VehicleStatus", "v1.16")
    assert uorb.layout_for_version("VehicleStatus", 3).size == 79  # PX4 main from 2026-03-19
    assert uorb.layout_for_version("VehicleStatus", 4).size == 83  # from 2026-04-13
    assert "accepts_offboard_setpoints" in uorb.layout_for_version("VehicleStatus", 4).names
    assert uorb.layout_for_version("VehicleStatus", 0, "v1.14").size == 71
    assert uorb.layout_for_version("VehicleOdometry", 0).size == 114  # one layout in every version
    assert uorb.px4_versions_with("VehicleStatus", 1) == ("v1.16", "v1.17")
    assert uorb.px4_versions_with("VehicleCommandAck", 1) == ("main",)


def test_unknown_combinations_are_refused_with_a_reason() -> None:
    with pytest.raises(uorb.UnknownLayoutError, match="name the PX4 version"):
        uorb.layout_for_version("VehicleStatus", 0)  # v1.14 and v1.15 differ
    with pytest.raises(uorb.UnknownLayoutError, match=r"version 9 is not carried \(known versions: \[0, 1, 2, 3, 4\]"):
        uorb.layout_for_version("VehicleStatus", 9)
    with pytest.raises(uorb.UnknownLayoutError, match=r"unknown PX4 version 'v1\.13'"):
        uorb.layout("VehicleStatus", "v1.13")
    with pytest.raises(uorb.UnknownLayoutError, match="no layouts of message 'PositionSetpointTriplet'"):
        uorb.layout("PositionSetpointTriplet", "main")


def test_version_suffixes_and_dds_names() -> None:
    assert versioned_name("vehicle_status", 2) == "vehicle_status_v2"
    assert versioned_name("vehicle_odometry", 0) == "vehicle_odometry"
    assert split_versioned_name("vehicle_command_ack_v1") == ("vehicle_command_ack", 1)
    assert split_versioned_name("vehicle_odometry") == ("vehicle_odometry", 0)
    assert dds_topic_name("/fmu/out/vehicle_status", 2, "px4_3") == "rt/px4_3/fmu/out/vehicle_status_v2"
    assert dds_topic_name("/fmu/out/vehicle_odometry") == "rt/fmu/out/vehicle_odometry"  # instance 0
    # names PX4 main sent in its CREATE TOPIC requests
    got = parse_dds_topic_name("rt/px4_3/fmu/in/register_ext_component_request_v1")
    assert got == DdsTopicName("px4_3", "/fmu/in/register_ext_component_request", 1)
    assert parse_dds_topic_name("rt/fmu/out/vehicle_local_position_v1") == DdsTopicName(
        "", "/fmu/out/vehicle_local_position", 1
    )
    assert parse_dds_topic_name("rq/px4_3/fmu/vehicle_commandRequest") is None
    assert parse_dds_topic_name("rt/px4_3/other") is None
    with pytest.raises(ValueError):
        dds_topic_name("vehicle_status")
