"""The faults the SITL's Zenoh role can reproduce (``--fault NAME``), as data: which topics each one silences.

Its own module, with no imports of the SITL's roles, so the autopilot's command line (``sitl.autopilot.server``)
can offer the names without importing the Zenoh role, which imports ``sitl.autopilot`` itself.
"""

from __future__ import annotations

__all__ = ["FAULTS", "silent_topics"]

FAULTS: dict[str, frozenset[str]] = {"silent-odometry": frozenset({"/fmu/out/vehicle_odometry"})}
"""``--fault`` name -> the topics it silences (token and publisher declared, no sample): ``silent-odometry`` is
PX4 main's startup race (its zenoh module takes uORB instance 0 of vehicle_odometry before the estimator when the
router is up first, so /fmu/out/vehicle_odometry never sends while vehicle_attitude and vehicle_local_position
do)."""


def silent_topics(faults: list[str] | tuple[str, ...]) -> frozenset[str]:
    """The topics the ``--fault`` names silence together."""
    return frozenset().union(*(FAULTS[f] for f in faults))
