"""VehicleThrustSetpoint: fields of PX4 msg/VehicleThrustSetpoint.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14", "v1.15", "v1.16", "v1.17", "main"),
        version=0,
        fields="""
            uint64 timestamp; uint64 timestamp_sample; float32[3] xyz
        """,
    ),
)
