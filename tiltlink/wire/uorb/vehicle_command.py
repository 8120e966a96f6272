"""VehicleCommand: fields of PX4 msg/VehicleCommand.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14",),
        version=0,
        fields="""
            uint64 timestamp; float32 param1; float32 param2; float32 param3; float32 param4; float64 param5;
            float64 param6; float32 param7; uint32 command; uint8 target_system; uint8 target_component;
            uint8 source_system; uint8 source_component; uint8 confirmation; bool from_external
        """,
    ),
    Revision(
        px4=("v1.15", "v1.16", "v1.17", "main"),
        version=0,
        fields="""
            uint64 timestamp; float32 param1; float32 param2; float32 param3; float32 param4; float64 param5;
            float64 param6; float32 param7; uint32 command; uint8 target_system; uint8 target_component;
            uint8 source_system; uint16 source_component; uint8 confirmation; bool from_external
        """,
    ),
)
