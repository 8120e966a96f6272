"""OffboardControlMode: fields of PX4 msg/OffboardControlMode.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14",),
        version=0,
        fields="""
            uint64 timestamp; bool position; bool velocity; bool acceleration; bool attitude; bool body_rate;
            bool actuator
        """,
    ),
    Revision(
        px4=("v1.15", "v1.16", "v1.17", "main"),
        version=0,
        fields="""
            uint64 timestamp; bool position; bool velocity; bool acceleration; bool attitude; bool body_rate;
            bool thrust_and_torque; bool direct_actuator
        """,
    ),
)
