"""The /reference/path trail of a flight log: which set-point poses it holds and when it is published.

One pose every ``TRAIL_SAMPLE_NS`` of log time, the newest ``TRAIL_POSES`` of them, published every
``TRAIL_PUBLISH_NS``: a 60 s trail at 2 messages per second, a few us per second of flight.
"""

from __future__ import annotations

from collections import deque
from typing import Generic, TypeVar

Pose = TypeVar("Pose")  # what one pose is to the caller: a dict, or its encoded JSON (the recorder)

TRAIL_SAMPLE_NS = 100_000_000
TRAIL_PUBLISH_NS = 500_000_000
TRAIL_POSES = 600
_NEVER = -(2**62)  # [ns] a log time before any


class ReferenceTrail(Generic[Pose]):
    """The trail's poses (``geometry_msgs/Pose``-shaped, as dicts or their JSON) by log time; no I/O. A log
    clock that went back (a reconnect in lockstep restarts the peer's clock) starts the trail over."""

    __slots__ = ("_poses", "_publish_ns", "_sample_ns", "poses", "publish_ns", "sample_ns")

    def __init__(
        self, sample_ns: int = TRAIL_SAMPLE_NS, publish_ns: int = TRAIL_PUBLISH_NS, poses: int = TRAIL_POSES
    ) -> None:
        self.sample_ns = sample_ns
        self.publish_ns = publish_ns
        self.poses = poses
        self._poses: deque[Pose] = deque(maxlen=poses)
        self._sample_ns = _NEVER  # log time of the last sample [ns]
        self._publish_ns = _NEVER  # log time of the last publication [ns]

    def add(self, t_ns: int, pose: Pose) -> list[Pose] | None:
        """Offer the set-point ``pose`` at log time ``t_ns`` [ns]; returns the trail to publish now, else None."""
        since = t_ns - self._sample_ns
        if 0 <= since < self.sample_ns:
            return None
        if since < 0:
            self._poses.clear()
            self._publish_ns = _NEVER
        self._sample_ns = t_ns
        self._poses.append(pose)
        if t_ns - self._publish_ns < self.publish_ns:
            return None
        self._publish_ns = t_ns
        return list(self._poses)
