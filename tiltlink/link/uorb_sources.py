"""Which of PX4's uORB topics the vehicle's state comes from, by what is offered and what actually sends.

PX4 main over Zenoh may declare ``/fmu/out/vehicle_odometry`` (its liveliness token) and never send a sample: its
zenoh module can take uORB instance 0 of vehicle_odometry before the estimator does when the router is up first
(4 of 5 starts seen that way), while vehicle_attitude (244 Hz) and vehicle_local_position (122 Hz) go on. So the
state is taken from whatever sends, by these priorities (``UorbTelemetry`` applies them sample by sample):

- attitude: vehicle_attitude, else vehicle_odometry;
- body rates: vehicle_angular_velocity (not in PX4's default list), else vehicle_odometry's, else differenced
  vehicle_attitude samples (``tiltlink.link.attitude_rates``: filtered, and said so);
- position and velocity: vehicle_local_position, else vehicle_odometry.

Where both send, the newer sample of the two is taken (PX4 fills both from the same estimator state). Pure.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from typing import NamedTuple

from tiltlink.link.attitude_rates import DEFAULT_CUTOFF_HZ

__all__ = [
    "ANGULAR_VELOCITY",
    "ATTITUDE",
    "DIFFERENCED",
    "LOCAL_POSITION",
    "MIN_EVIDENCE",
    "ODOMETRY",
    "POSE_TOPICS",
    "SOURCE_WAIT_S",
    "SourceWatch",
    "Sources",
    "choose_sources",
    "judge_sources",
    "silent_topics",
    "source_warnings",
]

ODOMETRY = "/fmu/out/vehicle_odometry"
ATTITUDE = "/fmu/out/vehicle_attitude"
ANGULAR_VELOCITY = "/fmu/out/vehicle_angular_velocity"
LOCAL_POSITION = "/fmu/out/vehicle_local_position"
POSE_TOPICS = (ATTITUDE, ANGULAR_VELOCITY, LOCAL_POSITION, ODOMETRY)
"""The topics the vehicle's state may come from."""
DIFFERENCED = f"vehicle_attitude differenced (low-pass {DEFAULT_CUTOFF_HZ:g} Hz)"
"""The rates source when no topic carries body rates."""
NONE = "none"
SOURCE_WAIT_S = 1.0
"""[s] how long a link waits after connecting for a first sample of each offered pose topic (PX4 sends them at
122-244 Hz) before it names the silent ones."""
MIN_EVIDENCE = 25
"""Samples another pose topic must have sent before a topic without any counts as silent (0.1 s of
vehicle_attitude): a lockstep vehicle sends nothing until it is streamed to, which is no verdict on any topic."""


def _short(topic: str) -> str:
    return topic.rsplit("/", 1)[1]


class Sources(NamedTuple):
    """The source of each part of the state: a topic's short name, :data:`DIFFERENCED` or ``none``."""

    attitude: str
    rates: str
    position: str

    def line(self) -> str:
        """``attitude: vehicle_attitude, rates: vehicle_angular_velocity, position: vehicle_local_position``."""
        return f"attitude: {self.attitude}, rates: {self.rates}, position: {self.position}"

    @property
    def complete(self) -> bool:
        """Every part has a source."""
        return NONE not in self


def choose_sources(sending: Collection[str]) -> Sources:
    """The sources used when the topics in ``sending`` (ROS names) deliver samples (see the module docstring)."""
    attitude = next((t for t in (ATTITUDE, ODOMETRY) if t in sending), None)
    rates = next((t for t in (ANGULAR_VELOCITY, ODOMETRY) if t in sending), None)
    position = next((t for t in (LOCAL_POSITION, ODOMETRY) if t in sending), None)
    return Sources(
        _short(attitude) if attitude else NONE,
        _short(rates) if rates else (DIFFERENCED if ATTITUDE in sending else NONE),
        _short(position) if position else NONE,
    )


def silent_topics(offered: Iterable[str], sending: Collection[str]) -> list[str]:
    """The pose topics PX4 offers (declared a token for) that have not sent a sample."""
    return [t for t in POSE_TOPICS if t in offered and t not in sending]


def judge_sources(offered: Collection[str], counts: Mapping[str, int]) -> tuple[Sources, list[str]] | None:
    """(sources, silent topics) from the samples ``counts`` of each topic since the connection, or None while
    that cannot be told: no pose sample yet, or an offered topic without one while no other has sent
    :data:`MIN_EVIDENCE`."""
    sending = [t for t in POSE_TOPICS if t in offered and counts.get(t, 0) > 0]
    if not sending:
        return None
    silent = silent_topics(offered, sending)
    if silent and max(counts[t] for t in sending) < MIN_EVIDENCE:
        return None
    return choose_sources(sending), silent


def source_warnings(
    sources: Sources, silent: Iterable[str], angular_velocity_offered: bool, odometry_hz: float
) -> list[str]:
    """What to warn about the sources: each silent topic, differenced rates, rates without vehicle_angular_velocity."""
    out = [
        f"PX4 offers {t} but sent no sample while its other pose topics did (PX4 main over Zenoh leaves "
        "vehicle_odometry silent when its zenoh module starts before the estimator); flying without it"
        for t in silent
    ]
    if sources.rates == DIFFERENCED:
        out.append(
            f"no topic carries body rates: they are {DIFFERENCED}, a few ms behind a gyro; add "
            "vehicle_angular_velocity to PX4's Zenoh topics (see docs/px4.md)"
        )
    elif not angular_velocity_offered:
        out.append(
            f"PX4 does not publish vehicle_angular_velocity: body rates come from vehicle_odometry ({odometry_hz:.0f} "
            "Hz); see the README to add it"
        )
    return out


class SourceWatch:
    """The sources of one connection: judged (:func:`judge_sources`) from the sample counts once they tell."""

    def __init__(self, offered: Iterable[str], angular_velocity_offered: bool) -> None:
        self.offered = [t for t in POSE_TOPICS if t in set(offered)]
        self.angular_velocity_offered = angular_velocity_offered
        self.sources: Sources | None = None
        """None until judged."""
        self.silent: list[str] = []

    def judge(self, counts: Mapping[str, int]) -> bool:
        """Decide ``sources`` and ``silent`` if ``counts`` (samples per topic since the connection) tell; True
        once decided."""
        if self.sources is not None:
            return True
        judged = judge_sources(self.offered, counts) if self.offered else None
        if judged is not None:
            self.sources, self.silent = judged
        return judged is not None

    def warnings(self, odometry_hz: float) -> list[str]:
        """:func:`source_warnings` once judged, else none."""
        if self.sources is None:
            return []
        return source_warnings(self.sources, self.silent, self.angular_velocity_offered, odometry_hz)
