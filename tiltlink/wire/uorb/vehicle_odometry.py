"""VehicleOdometry: fields of PX4 msg/VehicleOdometry.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14", "v1.15", "v1.16", "v1.17", "main"),
        version=0,
        fields="""
            uint64 timestamp; uint64 timestamp_sample; uint8 pose_frame; float32[3] position; float32[4] q;
            uint8 velocity_frame; float32[3] velocity; float32[3] angular_velocity; float32[3] position_variance;
            float32[3] orientation_variance; float32[3] velocity_variance; uint8 reset_counter; int8 quality
        """,
    ),
)
