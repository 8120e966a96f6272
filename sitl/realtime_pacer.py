"""Real-time pacing of the SITL's simulated clock: the one catch-up rule of the autopilot roles' real-time loops
(MAVLink, Zenoh, XRCE-DDS)."""

from __future__ import annotations

import time
from typing import Protocol

#: [s] behind the wall clock by more than this, the backlog is dropped instead of spiralling (machine busy)
BACKLOG_S = 0.25
#: physics steps run at most per ``catch_up``, so the loop still serves its link in between
BURST = 50


class Steppable(Protocol):
    t: float  # [s] simulated time
    dt: float  # [s] physics step

    def step(self) -> None: ...


class RealTimePacer:
    """Keeps ``core.t`` with the wall clock from the moment it is made: ``catch_up()`` runs the physics steps due
    now, ``wait()`` is the wall time [s] until the next one is due."""

    def __init__(self, core: Steppable) -> None:
        self.core = core
        self.t0 = time.monotonic()
        self.sim0 = core.t

    def catch_up(self) -> None:
        core, dt = self.core, self.core.dt
        now = time.monotonic()
        due = self.sim0 + (now - self.t0)
        if due - core.t > BACKLOG_S:
            self.t0 = now - (core.t - self.sim0)
            due = core.t
        budget = 0
        while core.t + 0.5 * dt <= due and budget < BURST:
            core.step()
            budget += 1

    def wait(self) -> float:
        core = self.core
        return max(0.0, (core.t + core.dt - self.sim0) - (time.monotonic() - self.t0))
