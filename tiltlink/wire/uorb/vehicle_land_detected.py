"""VehicleLandDetected: fields of PX4 msg/VehicleLandDetected.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14", "v1.15", "v1.16", "v1.17", "main"),
        version=0,
        fields="""
            uint64 timestamp; bool freefall; bool ground_contact; bool maybe_landed; bool landed;
            bool in_ground_effect; bool in_descend; bool has_low_throttle; bool vertical_movement;
            bool horizontal_movement; bool rotational_movement; bool close_to_ground_or_skipped_check;
            bool at_rest
        """,
    ),
)
