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

from collections.abc import Collection, Iterable
from typing import NamedTuple

from tiltlink.link.attitude_rates import DEFAULT_CUTOFF_HZ

__all__ = [
    "ANGULAR_VELOCITY",
    "ATTITUDE",
    "DIFFERENCED",
    "LOCAL_POSITION",
    "ODOMETRY",
    "POSE_TOPICS",
    "SOURCE_WAIT_S",
    "Sources",
    "choose_sources",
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


def source_warnings(
    sources: Sources, silent: Iterable[str], angular_velocity_offered: bool, odometry_hz: float
) -> list[str]:
    """What to warn about the sources: each silent topic, differenced rates, rates without vehicle_angular_velocity."""
    out = [
        f"PX4 offers {t} but sent no sample within {SOURCE_WAIT_S:g} s of the connection (PX4 main over Zenoh leaves "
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
