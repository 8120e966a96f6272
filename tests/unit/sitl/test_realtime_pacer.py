"""The SITL's real-time catch-up rule (sitl.realtime_pacer), shared by its three autopilot roles."""

from __future__ import annotations

import time

from sitl.realtime_pacer import BURST, RealTimePacer


class Clock:
    def __init__(self) -> None:
        self.t, self.dt, self.steps = 0.0, 0.001, 0

    def step(self) -> None:
        self.t += self.dt
        self.steps += 1


def test_a_backlog_is_worked_off_in_bursts_and_a_far_one_is_dropped() -> None:
    core = Clock()
    pacer = RealTimePacer(core)
    pacer.t0 = time.monotonic() - 0.1  # 100 steps behind: one burst at a time
    pacer.catch_up()
    assert core.steps == BURST
    pacer.catch_up()
    assert core.steps == 2 * BURST
    pacer.t0 = time.monotonic() - 10.0  # 10 s behind: dropped, the clock goes on from here
    pacer.catch_up()
    assert core.steps == 2 * BURST
