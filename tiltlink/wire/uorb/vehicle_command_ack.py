"""VehicleCommandAck: fields of PX4 msg/VehicleCommandAck.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14",),
        version=0,
        fields="""
            uint64 timestamp; uint32 command; uint8 result; uint8 result_param1; int32 result_param2;
            uint8 target_system; uint8 target_component; bool from_external
        """,
    ),
    Revision(
        px4=("v1.15", "v1.16", "v1.17"),
        version=0,
        fields="""
            uint64 timestamp; uint32 command; uint8 result; uint8 result_param1; int32 result_param2;
            uint8 target_system; uint16 target_component; bool from_external
        """,
    ),
    Revision(
        px4=("main",),
        version=1,
        fields="""
            uint64 timestamp; uint32 command; uint8 result; uint8 result_param1; int32 result_param2;
            uint8 target_system; uint16 target_component; bool from_external
        """,
    ),
)
