"""One revision of a uORB message: the PX4 versions that carry it, its MESSAGE_VERSION and its fields as data."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Revision"]


@dataclass(frozen=True)
class Revision:
    """The fields of one PX4 ``msg/<Message>.msg`` text, and where it applies.

    ``px4`` lists the PX4 versions (keys of :data:`tiltlink.wire.uorb.PX4_VERSIONS`) whose message has exactly
    these fields and this version; it is empty for a revision that lived on PX4 main only between pinned
    snapshots (``note`` says since when), reachable through its message version. ``version`` is the
    ``MESSAGE_VERSION`` constant (0 where the .msg has none, as before v1.16): a version above 0 puts the
    ``_vN`` suffix on the topic's uXRCE-DDS name. ``fields`` is the .msg field list, ``;``-separated.
    """

    px4: tuple[str, ...]
    version: int
    fields: str
    note: str = ""
