"""PX4's bridged topics as its uXRCE-DDS client announces them, and the message layouts they imply; pure.

PX4 creates one DDS topic per bridged uORB topic, named ``rt/<namespace>/fmu/{in,out}/<topic>[_vN]``; object ids
are build-specific, so everything here goes by those names (:class:`TopicMap` collects them from the session's
``EntityCreated`` events). The layouts of a message changed between PX4 releases, and what tells them apart is
what PX4 announces (:func:`resolve`):

- a ``_vN`` suffix: PX4 v1.16 or later (vehicle_status has version 1 there, 2 on main); each suffix names
  the message version whose layout is used;
- no suffix anywhere: v1.14 or v1.15; the ``vehicle_command`` service (a REPLIER) arrived in v1.15.

The PX4 versions consistent with every announced (message, version) are kept, the newest decides the messages
whose version alone does not (version 0 spans several layouts before v1.16). A ``--px4-version`` override takes
the place of that guess. A combination no carried PX4 version has, or a message version not carried, is refused
with one line naming the topic and what was seen.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from tiltlink.wire import uorb
from tiltlink.wire.cdr import Layout
from tiltlink.wire.uorb.names import VERSIONED_NAMES_SINCE, parse_dds_topic_name
from tiltlink.wire.uorb.topics import TOPICS

SERVICE_SINCE = "v1.15"
"""The first PX4 version with the vehicle_command service."""


class TopicError(ValueError):
    """What PX4 announced fits no layout carried; the message names the topic and what was seen."""


@dataclass
class TopicMap:
    """The bridged topics of one PX4 client session, by ROS name (``/fmu/out/vehicle_status``)."""

    dds: dict[str, str] = field(default_factory=dict)
    """ROS name -> PX4's DDS topic name (``rt/px4_1/fmu/out/vehicle_status_v2``), for the topics tiltlink knows."""
    versions: dict[str, int] = field(default_factory=dict)
    """ROS name -> the ``_vN`` of its DDS name (0: none)."""
    ros: dict[str, str] = field(default_factory=dict)
    """PX4's DDS topic name -> ROS name (inverse of ``dds``)."""
    namespace: str | None = None
    """The namespace of PX4's names ("" for instance 0; None before the first)."""
    versioned: bool = False
    """Some topic (known or not) carries a ``_vN`` suffix."""
    service: bool = False
    """PX4 created a replier or requester (the vehicle_command service, v1.15+)."""
    others: int = 0
    """Topics announced that tiltlink does not use."""

    def add_topic(self, dds_name: str) -> str | None:
        """A TOPIC PX4 created; returns its ROS name if tiltlink uses it."""
        parsed = parse_dds_topic_name(dds_name)
        if parsed is None:
            self.others += 1
            return None
        if parsed.version:
            self.versioned = True
        if self.namespace is None:
            self.namespace = parsed.namespace
        if parsed.topic not in TOPICS:
            self.others += 1
            return None
        self.dds[parsed.topic] = dds_name
        self.versions[parsed.topic] = parsed.version
        self.ros[dds_name] = parsed.topic
        return parsed.topic

    def seen(self) -> str:
        """What was announced, for messages."""
        names = ", ".join(sorted(self.dds.values())) or "no topic tiltlink uses"
        return f"{names}; {'a' if self.service else 'no'} vehicle_command service"


@dataclass(frozen=True)
class Resolved:
    """The layouts to use, by ROS name, and which PX4 version they were taken from."""

    layouts: Mapping[str, Layout]
    px4_version: str
    """The PX4 version whose layouts decide (the override, or the newest consistent with what was seen)."""
    candidates: tuple[str, ...]
    """The PX4 versions consistent with what was announced (empty with an override)."""

    def describe(self) -> str:
        if not self.candidates:
            return f"PX4 {self.px4_version} (--px4-version)"
        return "PX4 " + (" or ".join(self.candidates) if len(self.candidates) > 1 else self.candidates[0])


def candidates(topics: TopicMap) -> tuple[str, ...]:
    """The carried PX4 versions consistent with what PX4 announced; TopicError naming the topic that rules out
    the last of them."""
    first_versioned = uorb.PX4_VERSIONS.index(VERSIONED_NAMES_SINCE)
    keep = list(uorb.PX4_VERSIONS[first_versioned:] if topics.versioned else uorb.PX4_VERSIONS[:first_versioned])
    if not topics.versioned:
        since = uorb.PX4_VERSIONS.index(SERVICE_SINCE)
        keep = [p for p in keep if (uorb.PX4_VERSIONS.index(p) >= since) == topics.service]
    for ros, version in sorted(topics.versions.items()):
        message = TOPICS[ros].message
        with_version = uorb.px4_versions_with(message, version)
        if not with_version:
            continue  # a revision no release carries (PX4 main between snapshots): found by its version alone
        narrowed = [p for p in keep if p in with_version]
        if not narrowed:
            raise TopicError(
                f"PX4 announces {topics.dds[ros]} ({message} version {version}, as in PX4 {'/'.join(with_version)}) "
                f"but its other topics are not that version's (seen: {topics.seen()}): pass --px4-version"
            )
        keep = narrowed
    return tuple(keep)


def resolve(topics: TopicMap, needed: Iterable[str], px4_version: str | None = None) -> Resolved:
    """The layouts of the ``needed`` ROS topics PX4 announced (the others are left out), by their ``_vN`` and
    the PX4 version (``px4_version``, or the newest consistent one). Raises TopicError."""
    if px4_version is not None and px4_version not in uorb.PX4_VERSIONS:
        raise TopicError(f"--px4-version {px4_version}: not one of {', '.join(uorb.PX4_VERSIONS)}")
    found = () if px4_version is not None else candidates(topics)
    pick = px4_version or (found[-1] if found else uorb.PX4_VERSIONS[-1])
    layouts: dict[str, Layout] = {}
    for ros in needed:
        if ros not in topics.dds:
            continue
        message, version = TOPICS[ros].message, topics.versions[ros]
        try:
            layouts[ros] = uorb.layout_for_version(message, version, pick)
        except uorb.UnknownLayoutError as exc:
            raise TopicError(f"PX4 announces {topics.dds[ros]}: {exc} (seen: {topics.seen()})") from None
    return Resolved(layouts, pick, found)


__all__ = ["SERVICE_SINCE", "Resolved", "TopicError", "TopicMap", "candidates", "resolve"]
