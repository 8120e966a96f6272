"""PX4's names on Zenoh: key expressions, rmw_zenoh-style liveliness tokens, the GID, and the attachment.

Formats as PX4's zenoh module writes them (../shared/notes/px4-zenoh.md):

- data key: ``<domain>/<topic without leading slash>/px4_msgs::msg::dds_::<Type>_/RIHS01_<hash>``
- node token: ``@ros2_lv/<domain>/<zid>/0/0/NN/%/%/px4_<gid>``
- entity token (publisher MP, subscriber MS), entity id 11 for every entity as PX4 has it:
  ``@ros2_lv/<domain>/<zid>/0/11/<MP|MS>/%/%/px4_<gid>/<topic, / as %>/<type string>/::,7:,:,:,,``
  where the type string is ``px4_msgs::msg::dds_::<Type>_/RIHS01_<hash>``
- attachment (33 bytes, little endian): int64 sequence number, int64 time [us], uint8 16, 16-byte GID.

``zid`` is the session's Zenoh id in hex and ``gid`` the 16-byte GID in hex: ``aabbcc`` then zeros on PX4 SITL;
here the fourth byte is ``sysid - 1`` so that instances with different system ids differ (system 1 = PX4's).
"""

from __future__ import annotations

import struct
from typing import NamedTuple

from sitl.zenoh.messages import Topic

__all__ = [
    "ATTACHMENT_SIZE",
    "QOS",
    "Attachment",
    "decode_attachment",
    "encode_attachment",
    "entity_token",
    "gid_for",
    "key_expr",
    "node_token",
    "type_string",
]

QOS = "::,7:,:,:,,"
"""The QoS part PX4 writes into every entity token."""
ATTACHMENT_SIZE = 8 + 8 + 1 + 16
_ATTACHMENT = struct.Struct("<qqB16s")


def gid_for(sysid: int) -> bytes:
    """The 16-byte GID of the vehicle with MAV_SYS_ID ``sysid`` (1..255): ``aabbcc``, sysid - 1, zeros."""
    if not 1 <= sysid <= 255:
        raise ValueError(f"system id must be 1..255, got {sysid}")
    return bytes([0xAA, 0xBB, 0xCC, sysid - 1]) + bytes(12)


def type_string(topic: Topic) -> str:
    """``px4_msgs::msg::dds_::<Type>_/RIHS01_<hash>``: the last two segments of keys and tokens."""
    return f"px4_msgs::msg::dds_::{topic.type_name}_/RIHS01_{topic.type_hash}"


def key_expr(domain: int, topic: Topic) -> str:
    """The data key of ``topic`` in ``domain``, e.g. ``0/fmu/out/vehicle_odometry/px4_msgs::...``."""
    return f"{domain}/{topic.name.lstrip('/')}/{type_string(topic)}"


def node_token(domain: int, zid: str, gid: bytes) -> str:
    """The node's liveliness token (``NN``)."""
    return f"@ros2_lv/{domain}/{zid}/0/0/NN/%/%/px4_{gid.hex()}"


def entity_token(domain: int, zid: str, gid: bytes, topic: Topic, kind: str) -> str:
    """A publisher's (``kind`` "MP") or subscriber's ("MS") liveliness token."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"kind must be MP or MS, got {kind!r}")
    mangled = topic.name.replace("/", "%")
    return f"@ros2_lv/{domain}/{zid}/0/11/{kind}/%/%/px4_{gid.hex()}/{mangled}/{type_string(topic)}/{QOS}"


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
