"""VehicleStatus: fields of PX4 msg/VehicleStatus.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14",),
        version=0,
        fields="""
            uint64 timestamp; uint64 armed_time; uint64 takeoff_time; uint8 arming_state;
            uint8 latest_arming_reason; uint8 latest_disarming_reason; uint64 nav_state_timestamp;
            uint8 nav_state_user_intention; uint8 nav_state; uint16 failure_detector_status; uint8 hil_state;
            uint8 vehicle_type; bool failsafe; bool failsafe_and_user_took_over; bool gcs_connection_lost;
            uint8 gcs_connection_lost_counter; bool high_latency_data_link_lost; bool is_vtol;
            bool is_vtol_tailsitter; bool in_transition_mode; bool in_transition_to_fw; uint8 system_type;
            uint8 system_id; uint8 component_id; bool safety_button_available; bool safety_off;
            bool power_input_valid; bool usb_connected; bool open_drone_id_system_present;
            bool open_drone_id_system_healthy; bool parachute_system_present; bool parachute_system_healthy;
            bool avoidance_system_required; bool avoidance_system_valid; bool rc_calibration_in_progress;
            bool calibration_enabled; bool pre_flight_checks_pass
        """,
    ),
    Revision(
        px4=("v1.15",),
        version=0,
        fields="""
            uint64 timestamp; uint64 armed_time; uint64 takeoff_time; uint8 arming_state;
            uint8 latest_arming_reason; uint8 latest_disarming_reason; uint64 nav_state_timestamp;
            uint8 nav_state_user_intention; uint8 nav_state; uint8 executor_in_charge;
            uint32 valid_nav_states_mask; uint32 can_set_nav_states_mask; uint16 failure_detector_status;
            uint8 hil_state; uint8 vehicle_type; bool failsafe; bool failsafe_and_user_took_over;
            uint8 failsafe_defer_state; bool gcs_connection_lost; uint8 gcs_connection_lost_counter;
            bool high_latency_data_link_lost; bool is_vtol; bool is_vtol_tailsitter; bool in_transition_mode;
            bool in_transition_to_fw; uint8 system_type; uint8 system_id; uint8 component_id;
            bool safety_button_available; bool safety_off; bool power_input_valid; bool usb_connected;
            bool open_drone_id_system_present; bool open_drone_id_system_healthy; bool parachute_system_present;
            bool parachute_system_healthy; bool avoidance_system_required; bool avoidance_system_valid;
            bool rc_calibration_in_progress; bool calibration_enabled; bool pre_flight_checks_pass
        """,
    ),
    Revision(
        px4=("v1.16", "v1.17"),
        version=1,
        fields="""
            uint64 timestamp; uint64 armed_time; uint64 takeoff_time; uint8 arming_state;
            uint8 latest_arming_reason; uint8 latest_disarming_reason; uint64 nav_state_timestamp;
            uint8 nav_state_user_intention; uint8 nav_state; uint8 executor_in_charge;
            uint32 valid_nav_states_mask; uint32 can_set_nav_states_mask; uint16 failure_detector_status;
            uint8 hil_state; uint8 vehicle_type; bool failsafe; bool failsafe_and_user_took_over;
            uint8 failsafe_defer_state; bool gcs_connection_lost; uint8 gcs_connection_lost_counter;
            bool high_latency_data_link_lost; bool is_vtol; bool is_vtol_tailsitter; bool in_transition_mode;
            bool in_transition_to_fw; uint8 system_type; uint8 system_id; uint8 component_id;
            bool safety_button_available; bool safety_off; bool power_input_valid; bool usb_connected;
            bool open_drone_id_system_present; bool open_drone_id_system_healthy; bool parachute_system_present;
            bool parachute_system_healthy; bool rc_calibration_in_progress; bool calibration_enabled;
            bool pre_flight_checks_pass
        """,
    ),
    Revision(
        px4=("main",),
        version=2,
        fields="""
            uint64 timestamp; uint64 armed_time; uint64 takeoff_time; uint8 arming_state;
            uint8 latest_arming_reason; uint8 latest_disarming_reason; uint64 nav_state_timestamp;
            uint8 nav_state_user_intention; uint8 nav_state; uint8 executor_in_charge; uint8 nav_state_display;
            uint32 valid_nav_states_mask; uint32 can_set_nav_states_mask; uint16 failure_detector_status;
            uint8 hil_state; uint8 vehicle_type; bool failsafe; bool failsafe_and_user_took_over;
            uint8 failsafe_defer_state; bool gcs_connection_lost; uint8 gcs_connection_lost_counter;
            bool high_latency_data_link_lost; bool is_vtol; bool is_vtol_tailsitter; bool in_transition_mode;
            bool in_transition_to_fw; uint8 system_type; uint8 system_id; uint8 component_id;
            bool safety_button_available; bool safety_off; bool power_input_valid; bool usb_connected;
            bool open_drone_id_system_present; bool open_drone_id_system_healthy; bool parachute_system_present;
            bool parachute_system_healthy; bool traffic_avoidance_system_present;
            bool rc_calibration_in_progress; bool calibration_enabled; bool pre_flight_checks_pass
        """,
    ),
    Revision(
        px4=(),
        version=3,
        note="PX4 main since 2026-03-19 (px4_msgs 9b33349)",
        fields="""
            uint64 timestamp; uint64 armed_time; uint64 takeoff_time; uint8 arming_state;
            uint8 latest_arming_reason; uint8 latest_disarming_reason; uint64 nav_state_timestamp;
            uint8 nav_state_user_intention; uint8 nav_state; uint8 executor_in_charge; uint8 nav_state_display;
            uint32 valid_nav_states_mask; uint32 can_set_nav_states_mask; uint8 hil_state; uint8 vehicle_type;
            bool failsafe; bool failsafe_and_user_took_over; uint8 failsafe_defer_state;
            bool gcs_connection_lost; uint8 gcs_connection_lost_counter; bool high_latency_data_link_lost;
            bool is_vtol; bool is_vtol_tailsitter; bool in_transition_mode; bool in_transition_to_fw;
            uint8 system_type; uint8 system_id; uint8 component_id; bool safety_button_available;
            bool safety_off; bool power_input_valid; bool usb_connected; bool open_drone_id_system_present;
            bool open_drone_id_system_healthy; bool parachute_system_present; bool parachute_system_healthy;
            bool traffic_avoidance_system_present; bool rc_calibration_in_progress; bool calibration_enabled;
            bool pre_flight_checks_pass
        """,
    ),
    Revision(
        px4=(),
        version=4,
        note="PX4 main since 2026-04-13 (px4_msgs 1f3cf7c)",
        fields="""
            uint64 timestamp; uint64 armed_time; uint64 takeoff_time; uint8 arming_state;
            uint8 latest_arming_reason; uint8 latest_disarming_reason; uint64 nav_state_timestamp;
            uint8 nav_state_user_intention; uint8 nav_state; uint8 executor_in_charge; uint8 nav_state_display;
            bool accepts_offboard_setpoints; uint32 valid_nav_states_mask; uint32 can_set_nav_states_mask;
            uint8 hil_state; uint8 vehicle_type; bool failsafe; bool failsafe_and_user_took_over;
            uint8 failsafe_defer_state; bool gcs_connection_lost; uint8 gcs_connection_lost_counter;
            bool high_latency_data_link_lost; bool is_vtol; bool is_vtol_tailsitter; bool in_transition_mode;
            bool in_transition_to_fw; uint8 system_type; uint8 system_id; uint8 component_id;
            bool safety_button_available; bool safety_off; bool power_input_valid; bool usb_connected;
            bool open_drone_id_system_present; bool open_drone_id_system_healthy; bool parachute_system_present;
            bool parachute_system_healthy; bool traffic_avoidance_system_present;
            bool rc_calibration_in_progress; bool calibration_enabled; bool pre_flight_checks_pass
        """,
    ),
)
