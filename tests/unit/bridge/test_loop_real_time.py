"""The real-time bridge loop on a fake clock: one set point per timer deadline, and after a send that blocked for
several periods one set point, the missed deadlines skipped and counted, no burst of catch-up set points.

The fake link's ``poll(timeout)`` sleeps the whole timeout on the fake clock (every monotonic reading in the
process comes from it during the test) and brings a fresh sample of a vehicle resting on the ground."""

from __future__ import annotations

import itertools
import time

import pytest

from tests.unit.bridge.test_loop_fake_link import CONFIG, DT, FakeLink
from tiltlink.bridge import EXIT_TELEMETRY, Bridge, BridgeError, BridgeOptions
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.link.vehicle import Commands


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


class RealTimeFake(FakeLink):
    """A PX4 in real time: telemetry whenever the bridge waits; ``stall`` makes the send of set point number
    ``stall[0]`` block for ``stall[1]`` periods."""

    def __init__(self, clock: FakeClock, stall: tuple[int, float]) -> None:
        super().__init__()
        self.clock = clock
        self.stall = stall
        self.polls = 0

    def poll(self, timeout: float) -> int:
        self.polls += 1
        self.clock.now += max(0.0, timeout)
        tel = self.telemetry
        tel.attitude((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        tel.position((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        tel.t_att = tel.t_pos = tel.arr_att = tel.arr_pos = self.clock.now
        tel.note_first_samples()
        return 2

    def send_setpoint(self, commands: Commands, time_usec: int, armed: bool) -> None:
        self.setpoints.append((self.clock.now, commands))
        if len(self.setpoints) == self.stall[0]:
            self.clock.now += self.stall[1] * DT


@pytest.mark.parametrize(("stall_periods", "skips", "gap_after"), [(0.8, 0, 0.2), (1.8, 1, 1.2), (5.3, 4, 0.7)])
def test_a_blocked_send_is_followed_by_one_set_point_per_deadline_never_a_burst(
    monkeypatch: pytest.MonkeyPatch, stall_periods: float, skips: int, gap_after: float
) -> None:
    clock = FakeClock()
    monkeypatch.setattr(time, "monotonic", clock)
    monkeypatch.setattr(time, "perf_counter", clock)
    link = RealTimeFake(clock, stall=(120, stall_periods))
    opts = BridgeOptions(output="rates", rate=1.0 / DT, lockstep=False, prestream=0.2, vehicle_check=False)
    mission = Mission(make_scenario("hover", duration=0.5), takeoff=0.3, settle=0.1, land=0.3)
    bridge = Bridge(opts, lambda: link, Controller(CONFIG), mission, say=lambda s: None)
    stats = bridge.run()
    times = [t for t, _ in link.setpoints]
    gaps = [b - a for a, b in itertools.pairwise(times)]
    assert len(times) > 150
    assert min(gaps) >= 0.5 * DT - 1e-9, "two set points within half a period: a catch-up burst"
    stalled = 119  # the gap from the blocked send's set point to the next one
    if stall_periods < 1.0:  # blocked within its period: the next deadline is still ahead, on time
        assert gaps[stalled] == pytest.approx(DT, abs=1e-9)
    else:  # one set point as soon as the send returns, then the next deadline at least half a period on
        assert gaps[stalled] == pytest.approx(stall_periods * DT, abs=1e-9)
        assert gaps[stalled + 1] == pytest.approx(gap_after * DT, abs=1e-9)
    assert all(g == pytest.approx(DT, abs=1e-9) for g in gaps[:stalled] + gaps[stalled + 2 :])
    assert stats.skipped_deadlines == skips
    assert link.polls < 3 * len(times), "the loop sleeps until the deadline instead of polling between cycles"


class DrainingFake(RealTimeFake):
    """A PX4 whose samples the link takes at each deadline (``take_until``), each with the time it arrived: from
    set point ``late_from`` on, the newest sample arrived ``lag`` before the deadline it is taken at."""

    def __init__(self, clock: FakeClock, late_from: int, lag: float) -> None:
        super().__init__(clock, stall=(0, 0.0))
        self.late_from, self.lag = late_from, lag
        self.ends: list[float] = []

    def take_until(self, end: float) -> int:
        self.ends.append(end)
        self.clock.now = max(self.clock.now, end)
        lag = self.lag if len(self.setpoints) >= self.late_from else 0.0
        tel = self.telemetry
        tel.attitude((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        tel.position((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        tel.t_att = tel.t_pos = tel.arr_att = tel.arr_pos = end - lag
        tel.note_first_samples()
        return 2


@pytest.mark.parametrize(("lag", "stale"), [(0.6 * DT, False), (0.05 + DT, True)])
def test_real_time_takes_once_per_deadline_and_judges_staleness_by_arrival_not_by_take(
    monkeypatch: pytest.MonkeyPatch, lag: float, stale: bool
) -> None:
    clock = FakeClock()
    monkeypatch.setattr(time, "monotonic", clock)
    monkeypatch.setattr(time, "perf_counter", clock)
    link = DrainingFake(clock, late_from=150, lag=lag)
    opts = BridgeOptions(output="rates", rate=1.0 / DT, lockstep=False, prestream=0.2, vehicle_check=False)
    mission = Mission(make_scenario("hover", duration=0.5), takeoff=0.3, settle=0.1, land=0.3)
    bridge = Bridge(opts, lambda: link, Controller(CONFIG), mission, say=lambda s: None)
    if stale:  # taken at the deadline, but it arrived more than max_age (50 ms) before: stale, held, then lost
        with pytest.raises(BridgeError) as info:
            bridge.run()
        assert info.value.code == EXIT_TELEMETRY and "stale" in str(info.value)
        assert 150 <= len(link.setpoints) < 150 + (opts.grace + 0.05) / DT
        return
    bridge.run()
    flight = link.ends[-150:]
    assert all(b - a == pytest.approx(DT, abs=1e-9) for a, b in itertools.pairwise(flight))  # one take per deadline
    assert link.polls < 20, "the loop polls between deadlines instead of one take per cycle"
