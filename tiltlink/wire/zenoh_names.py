"""PX4's names on Zenoh (rmw_zenoh style): data keys, liveliness tokens, the GID, the attachment, and the topics.

Formats as PX4's zenoh module writes them (PX4 main, about v1.17; Zenoh is experimental in v1.16):

- data key: ``<domain>/<topic without leading slash>/px4_msgs::msg::dds_::<Type>_/RIHS01_<64 hex>``; topic
  names carry no ``_vN`` suffix (the type hash changes instead). A publisher to PX4 needs the exact key: PX4
  subscribes to the literal key, hash included, so a client reads the keys from PX4's tokens at run time.
- node token: ``@ros2_lv/<domain>/<zid>/0/0/NN/%/%/px4_<gid>``
- entity token, publisher ``MP`` or subscriber ``MS``, entity id 11 for every entity as PX4 has it:
  ``@ros2_lv/<domain>/<zid>/0/11/<MP|MS>/%/%/px4_<gid>/<topic, / as %>/<type>/RIHS01_<hash>/::,7:,:,:,,``
- attachment (33 bytes, little endian): int64 sequence number, int64 time [us], uint8 16, 16-byte GID.

``zid`` is the session's Zenoh id in hex and ``gid`` the 16-byte GID in hex: ``aabbcc`` then zeros on PX4 SITL;
:func:`gid_for` makes the fourth byte ``sysid - 1`` so that instances with different system ids differ.

The payload is the CDR body of :mod:`tiltlink.wire.cdr` behind the 4-byte encapsulation header, in the layouts
of :data:`ZENOH_PX4_VERSION` (:mod:`tiltlink.wire.uorb`).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import NamedTuple

from tiltlink.wire import uorb
from tiltlink.wire.cdr import Layout
from tiltlink.wire.uorb.topics import BRIDGED_TOPICS

__all__ = [
    "ATTACHMENT_SIZE",
    "QOS",
    "RIHS01_HASHES",
    "ZENOH_INPUTS",
    "ZENOH_OUTPUTS",
    "ZENOH_PX4_VERSION",
    "ZENOH_TOPICS",
    "Attachment",
    "Endpoint",
    "ZenohTopic",
    "data_key",
    "decode_attachment",
    "encode_attachment",
    "entity_token",
    "gid_for",
    "node_token",
    "parse_token",
    "ros_type",
    "token_key",
    "type_string",
]

ZENOH_PX4_VERSION = "main"
"""The PX4 version whose layouts the Zenoh bridge speaks (the only one with the Zenoh module seen on the wire)."""
QOS = "::,7:,:,:,,"
"""The QoS part PX4 writes into every entity token."""
ATTACHMENT_SIZE = 8 + 8 + 1 + 16
_ATTACHMENT = struct.Struct("<qqB16s")

RIHS01_HASHES: dict[str, str] = {
    "/fmu/in/offboard_control_mode": "e87463f252f320d2f197d1feadd643b8645e5ef53a2b158dccfdf11372e00f9f",
    "/fmu/in/actuator_motors": "78573ab1d26b08f3f494a16476cc896af5f8dceb64f6f723b4a2533ff2fbd321",
    "/fmu/in/vehicle_thrust_setpoint": "5b8b4a61e95ed82423c5fc0f84ecf29f9826a133865b9ffffa1be73977bff738",
    "/fmu/in/vehicle_torque_setpoint": "d7b656099f58e33581992e4935818baf4ae9d7b0b2d28e03e9a67a21c8e1cb0e",
    "/fmu/in/vehicle_rates_setpoint": "dd5600094f522966ef850e22847b52fa6addb66795b4631c69a2ce0a8efe4063",
    "/fmu/in/vehicle_command": "1f0ab537807e2e20e04826633ea2c52e5431bea8eb0187152ff23bd07f1dd30b",
    "/fmu/out/vehicle_command_ack": "36038d69f9db90980fb8fe154f27f22dffed0c35e530b32413cf0456aa8a29e2",
    "/fmu/out/vehicle_odometry": "4295b96ad312084aa35c84bdcec65ba2f57eb4f6a293d57d52d95acbe99ff817",
    "/fmu/out/vehicle_attitude": "9af74ac6c01335f3a8612e3579d4eaa89a9d81550d933ed057f5d6252dc7e50c",
    "/fmu/out/vehicle_angular_velocity": "a9085b1ed1b428c4e7a6c7f5564f3c0b026de1c5791c3362dd1982092a7699da",
    "/fmu/out/vehicle_status": "b98c704379561e2bfa2a83902bea00bb14357240659617df3a8be1e209747e97",
    "/fmu/out/vehicle_land_detected": "ced22fc1699e2a3746a1fa86aa4b5463b42f5b9c97e7913063365a04d8324901",
    "/fmu/out/vehicle_local_position": "690ad535169297241c696494adbd98bbdc45566645026fe7963513a29a1bf144",
    "/fmu/out/sensor_combined": "e8bb561edb3106315085519255a844e4420677c58bb5dece8f7e3005f9e91d4c",
    "/fmu/out/battery_status": "92fd1f3af4149312736945b5a3537b61e5268fca090d27abbb3b8ba243a5df8e",
    "/fmu/out/mode_completed": "9b2bbfcc9a544dd64c8e534a342c6b4567c8486c376e724453d0f4b86f3ee21d",
    "/fmu/in/mode_completed": "9b2bbfcc9a544dd64c8e534a342c6b4567c8486c376e724453d0f4b86f3ee21d",
}
"""ROS topic -> the RIHS01 type hash PX4 main (March 2026, SITL) put in its keys: what the SITL sends as PX4.
Hashes are computed from the message definitions at PX4's build, so tiltlink reads them from PX4's tokens."""


def ros_type(message: str) -> str:
    """``VehicleOdometry`` -> ``px4_msgs::msg::dds_::VehicleOdometry_``."""
    return f"px4_msgs::msg::dds_::{message}_"


def type_string(message: str, type_hash: str) -> str:
    """``px4_msgs::msg::dds_::<Type>_/RIHS01_<hash>``: the last two segments of keys and tokens."""
    return f"{ros_type(message)}/RIHS01_{type_hash}"


def data_key(domain: int, topic: str, message: str, type_hash: str) -> str:
    """The data key of ROS topic ``topic`` (``/fmu/out/...``) in ``domain``."""
    return f"{domain}/{topic.lstrip('/')}/{type_string(message, type_hash)}"


@dataclass(frozen=True)
class ZenohTopic:
    """One topic as PX4 bridges it over Zenoh: ROS name, message type, layout and RIHS01 type hash."""

    name: str
    """``/fmu/out/vehicle_odometry``."""
    type_name: str
    """``VehicleOdometry``."""
    layout: Layout
    type_hash: str
    """64 hex digits."""

    @property
    def direction(self) -> str:
        """``out`` (PX4 publishes) or ``in`` (PX4 subscribes)."""
        return self.name.split("/")[2]

    def key(self, domain: int) -> str:
        """The data key in ``domain``."""
        return data_key(domain, self.name, self.type_name, self.type_hash)


ZENOH_TOPICS: dict[str, ZenohTopic] = {
    name: ZenohTopic(
        name, BRIDGED_TOPICS[name].message, uorb.layout(BRIDGED_TOPICS[name].message, ZENOH_PX4_VERSION), h
    )
    for name, h in RIHS01_HASHES.items()
}
"""ROS name -> topic, for every topic the Zenoh link and the SITL's Zenoh role may bridge."""
ZENOH_INPUTS: tuple[ZenohTopic, ...] = tuple(t for t in ZENOH_TOPICS.values() if t.direction == "in")
"""What PX4 subscribes to (set points, offboard_control_mode, vehicle_command, mode_completed)."""
ZENOH_OUTPUTS: tuple[ZenohTopic, ...] = tuple(t for t in ZENOH_TOPICS.values() if t.direction == "out")
"""Everything PX4 may publish of these (vehicle_angular_velocity only when added to its list)."""


def node_token(domain: int, zid: str, gid: bytes) -> str:
    """The node's liveliness token (``NN``)."""
    return f"@ros2_lv/{domain}/{zid}/0/0/NN/%/%/px4_{gid.hex()}"


def entity_token(domain: int, zid: str, gid: bytes, topic: ZenohTopic, kind: str) -> str:
    """A publisher's (``kind`` "MP") or subscriber's ("MS") liveliness token."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"kind must be MP or MS, got {kind!r}")
    mangled = topic.name.replace("/", "%")
    types = type_string(topic.type_name, topic.type_hash)
    return f"@ros2_lv/{domain}/{zid}/0/11/{kind}/%/%/px4_{gid.hex()}/{mangled}/{types}/{QOS}"


def token_key(domain: int) -> str:
    """The key expression matching every rmw_zenoh liveliness token of ``domain``."""
    return f"@ros2_lv/{domain}/**"


@dataclass(frozen=True)
class Endpoint:
    """One of PX4's publishers or subscribers, as its liveliness token describes it."""

    domain: int
    zid: str
    """The session id of the PX4 instance."""
    kind: str
    """``MP`` (PX4 publishes) or ``MS`` (PX4 subscribes)."""
    node: str
    topic: str
    """``/fmu/out/vehicle_odometry``."""
    ros_type: str
    """``px4_msgs::msg::dds_::VehicleOdometry_``."""
    type_hash: str
    """``RIHS01_<64 hex>``."""

    @property
    def key(self) -> str:
        """The data key this endpoint publishes on or subscribes to."""
        return f"{self.domain}/{self.topic.lstrip('/')}/{self.ros_type}/{self.type_hash}"


def parse_token(token: str) -> Endpoint | None:
    """The endpoint an entity token declares, or None for node tokens and anything that is not one."""
    parts = token.split("/")
    if len(parts) < 12 or parts[0] != "@ros2_lv" or parts[5] not in ("MP", "MS"):
        return None
    try:
        domain = int(parts[1])
    except ValueError:
        return None
    topic, ros_type_name, type_hash = parts[9], parts[10], parts[11]
    if not topic.startswith("%") or not type_hash.startswith("RIHS01_") or "::" not in ros_type_name:
        return None
    return Endpoint(domain, parts[2], parts[5], parts[8], topic.replace("%", "/"), ros_type_name, type_hash)


def gid_for(sysid: int) -> bytes:
    """The 16-byte GID of the vehicle with MAV_SYS_ID ``sysid`` (1..255): ``aabbcc``, sysid - 1, zeros."""
    if not 1 <= sysid <= 255:
        raise ValueError(f"system id must be 1..255, got {sysid}")
    return bytes([0xAA, 0xBB, 0xCC, sysid - 1]) + bytes(12)


class Attachment(NamedTuple):
    """What rmw_zenoh attaches to every sample."""

    sequence: int
    time_us: int
    gid: bytes


def encode_attachment(sequence: int, time_us: int, gid: bytes) -> bytes:
    """33 bytes: sequence number, time [us], GID length 16, GID."""
    if len(gid) != 16:
        raise ValueError("a GID has 16 bytes")
    return _ATTACHMENT.pack(sequence, time_us, 16, gid)


def decode_attachment(data: bytes) -> Attachment:
    """Inverse of :func:`encode_attachment`; raises ValueError for anything else."""
    if len(data) != ATTACHMENT_SIZE:
        raise ValueError(f"an attachment has {ATTACHMENT_SIZE} bytes, got {len(data)}")
    seq, t_us, n, gid = _ATTACHMENT.unpack(data)
    if n != 16:
        raise ValueError(f"GID length {n}, expected 16")
    return Attachment(seq, t_us, gid)
