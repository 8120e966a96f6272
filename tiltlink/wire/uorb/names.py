"""How PX4 names its bridged topics: the ``_vN`` version suffix and the uXRCE-DDS ``rt/`` names.

- ROS topic names (``/fmu/out/vehicle_status``) are the same on every bridge and version.
- Zenoh keys carry the ROS name without a suffix (what changes is the RIHS01 type hash in the key).
- uXRCE-DDS topic names are ``rt/<namespace>/fmu/{in,out}/<topic>[_vN]``: instance 0 has no namespace
  (``rt/fmu/out/vehicle_odometry``), instance N ``px4_N`` (or ``PX4_UXRCE_DDS_NS``); from v1.16 on, ``_vN`` is
  appended when the message's MESSAGE_VERSION N is not 0 (``vehicle_status_v1`` in v1.16). The suffix is the
  reliable way to tell a changed layout apart: PX4 bumps the version when it changes a versioned message.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = [
    "VERSIONED_NAMES_SINCE",
    "DdsTopicName",
    "dds_topic_name",
    "parse_dds_topic_name",
    "split_versioned_name",
    "versioned_name",
]

VERSIONED_NAMES_SINCE = "v1.16"
"""The first PX4 version whose uXRCE-DDS topic names carry ``_vN`` (v1.14 and v1.15 have no message versions)."""

_SUFFIX = re.compile(r"^(.*)_v(\d+)$")


def versioned_name(topic: str, version: int) -> str:
    """``topic`` with PX4's ``_vN`` suffix (none for version 0)."""
    if version < 0:
        raise ValueError(f"message version must be >= 0, got {version}")
    return f"{topic}_v{version}" if version else topic


def split_versioned_name(name: str) -> tuple[str, int]:
    """``vehicle_status_v2`` -> (``vehicle_status``, 2); a name without a suffix has version 0."""
    m = _SUFFIX.match(name)
    return (m.group(1), int(m.group(2))) if m else (name, 0)


@dataclass(frozen=True)
class DdsTopicName:
    """A uXRCE-DDS topic name taken apart."""

    namespace: str
    """``px4_3``, or "" for instance 0."""
    topic: str
    """The ROS topic name without suffix, e.g. ``/fmu/out/vehicle_status``."""
    version: int
    """The ``_vN`` suffix (0: none)."""


def dds_topic_name(topic: str, version: int = 0, namespace: str = "") -> str:
    """``rt/<namespace>/fmu/...[_vN]`` for the ROS topic ``topic`` (``/fmu/out/...``)."""
    if not topic.startswith("/fmu/"):
        raise ValueError(f"not a PX4 bridged topic: {topic!r}")
    prefix = f"rt/{namespace.strip('/')}" if namespace.strip("/") else "rt"
    return prefix + versioned_name(topic, version)


def parse_dds_topic_name(name: str) -> DdsTopicName | None:
    """Inverse of :func:`dds_topic_name`; None for a name that is not ``rt/[<ns>/]fmu/...``."""
    if not name.startswith("rt/"):
        return None
    rest = name[2:]  # "/px4_3/fmu/out/vehicle_status_v2"
    at = rest.find("/fmu/")
    if at < 0:
        return None
    base, version = split_versioned_name(rest[at:])
    return DdsTopicName(rest[1:at] if at > 0 else "", base, version)
