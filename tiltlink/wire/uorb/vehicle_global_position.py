"""VehicleGlobalPosition: fields of PX4 msg/VehicleGlobalPosition.msg per revision (generated from PX4/px4_msgs)."""

from tiltlink.wire.uorb.revision import Revision

REVISIONS = (
    Revision(
        px4=("v1.14", "v1.15"),
        version=0,
        fields="""
            uint64 timestamp; uint64 timestamp_sample; float64 lat; float64 lon; float32 alt; float32 alt_ellipsoid;
            float32 delta_alt; uint8 lat_lon_reset_counter; uint8 alt_reset_counter; float32 eph; float32 epv;
            float32 terrain_alt; bool terrain_alt_valid; bool dead_reckoning
        """,
    ),
    Revision(
        px4=("v1.16", "v1.17", "main"),
        version=0,
        fields="""
            uint64 timestamp; uint64 timestamp_sample; float64 lat; float64 lon; float32 alt; float32 alt_ellipsoid;
            bool lat_lon_valid; bool alt_valid; float32 delta_alt; float32 delta_terrain;
            uint8 lat_lon_reset_counter; uint8 alt_reset_counter; uint8 terrain_reset_counter; float32 eph;
            float32 epv; float32 terrain_alt; bool terrain_alt_valid; bool dead_reckoning
        """,
    ),
)
