"""PX4's topics and their exact keys, read from its liveliness tokens (rmw_zenoh style) at run time.

PX4 declares one token per publisher (``MP``) and subscriber (``MS``), e.g.
``@ros2_lv/0/<zid>/0/11/MS/%/%/px4_aabbcc.../%fmu%in%actuator_motors/
px4_msgs::msg::dds_::ActuatorMotors_/RIHS01_<64 hex>/<qos>``
(``/`` in the topic written as ``%``). The data key is ``<domain>/<topic without leading slash>/<type>/RIHS01_<hash>``.
The hashes depend on PX4's build, so they are never hard-coded here: a publisher to PX4 needs the exact key.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Endpoint:
    """One of PX4's publishers or subscribers, as its liveliness token describes it."""

    domain: int
    zid: str  # the session id of the PX4 instance
    kind: str  # "MP" (PX4 publishes) or "MS" (PX4 subscribes)
    node: str
    topic: str  # "/fmu/out/vehicle_odometry"
    ros_type: str  # "px4_msgs::msg::dds_::VehicleOdometry_"
    type_hash: str  # "RIHS01_<64 hex>"

    @property
    def key(self) -> str:
        return f"{self.domain}/{self.topic.lstrip('/')}/{self.ros_type}/{self.type_hash}"


def parse_token(token: str) -> Endpoint | None:
    """The endpoint a liveliness token declares, or None for node tokens and anything that is not one."""
    parts = token.split("/")
    if len(parts) < 12 or parts[0] != "@ros2_lv" or parts[5] not in ("MP", "MS"):
        return None
    try:
        domain = int(parts[1])
    except ValueError:
        return None
    topic, ros_type, type_hash = parts[9], parts[10], parts[11]
    if not topic.startswith("%") or not type_hash.startswith("RIHS01_") or "::" not in ros_type:
        return None
    return Endpoint(domain, parts[2], parts[5], parts[8], topic.replace("%", "/"), ros_type, type_hash)


def token_key(domain: int) -> str:
    """The key expression matching every rmw_zenoh liveliness token of ``domain``."""
    return f"@ros2_lv/{domain}/**"


__all__ = ["Endpoint", "parse_token", "token_key"]
