"""TimerTicks, the real-time schedule, on a fake clock: one cycle per deadline, a late cycle is one cycle and the
deadlines it missed are skipped and counted, never made up by cycles back to back."""

from __future__ import annotations

import random

import pytest

from tiltlink.bridge.scheduler import TimerTicks

P = 0.004  # 250 Hz


def test_the_first_call_is_due_at_once_and_the_next_one_a_period_later():
    t = TimerTicks(P)
    assert t.due(100.0) and not t.late
    assert not t.due(100.0 + 0.5 * P)
    assert t.wait(100.0 + 0.25 * P) == pytest.approx(0.75 * P)  # no cap: sleep until the deadline
    assert t.due(100.0 + P) and not t.late and t.skipped == 0


def test_deadlines_stay_on_the_grid_when_cycles_wake_a_little_late():
    t = TimerTicks(P)
    t.due(0.0)
    for k in range(1, 50):
        assert t.due(k * P + 0.3 * P)  # every wake-up 30 % of a period late
        assert t.next_tick == pytest.approx((k + 1) * P)  # the grid does not drift by the wake-up delay
    assert t.skipped == 0 and not t.late


def test_a_cycle_late_by_less_than_half_a_period_keeps_the_next_deadline():
    t = TimerTicks(P)
    t.due(0.0)
    assert t.due(1.4 * P) and not t.late
    assert not t.due(1.9 * P) and t.due(2.0 * P) and t.skipped == 0


def test_a_cycle_late_by_more_than_half_a_period_is_not_followed_by_another_within_half_a_period():
    t = TimerTicks(P)
    t.due(0.0)
    assert t.due(1.9 * P)  # the deadline at 1 P, run at 1.9 P: the one at 2 P would follow 0.1 P later
    assert not t.late, "less than a period behind"
    assert not t.due(2.0 * P) and not t.due(2.9 * P), "no catch-up cycle"
    assert t.skipped == 1 and t.due(3.0 * P)


def test_a_stall_of_several_periods_gives_one_cycle_skips_the_missed_deadlines_and_counts_them():
    t = TimerTicks(P)
    t.due(0.0)
    assert t.due(5.5 * P)  # deadlines at 1, 2, 3, 4, 5 P passed: one cycle now for all of them
    assert t.late and t.skipped == 4
    assert t.next_tick == pytest.approx(6.0 * P)
    assert not t.due(5.6 * P) and not t.due(5.99 * P), "no burst after the stall"
    assert t.due(6.0 * P) and not t.late and t.skipped == 4


def test_a_wake_up_exactly_on_a_later_deadline_schedules_the_one_after_it():
    t = TimerTicks(0.5)  # exact in binary: no rounding
    t.due(1.0)
    assert t.due(3.0) and t.skipped == 3  # deadlines 1.5, 2.0, 2.5 and 3.0 passed: one cycle, three skipped
    assert t.next_tick > 3.0 and t.next_tick == pytest.approx(3.5)


def test_any_wake_up_pattern_gives_at_most_one_cycle_per_wake_and_accounts_for_every_deadline():
    rng = random.Random(7)
    t = TimerTicks(P)
    now, cycles, last_cycle = 0.0, 0, None
    for _ in range(20000):
        now += rng.choice((0.1, 0.5, 0.9, 1.0, 1.7, 6.3)) * P * rng.random()
        before = t.skipped
        if t.due(now):
            assert not t.due(now), "a second cycle at the same instant"
            assert t.next_tick > now
            if last_cycle is not None:
                assert now - last_cycle >= 0.5 * P - 1e-12, "two cycles within half a period"
            last_cycle = now
            cycles += 1
        else:
            assert t.skipped == before
    deadlines_passed = int(now // P) + 1  # the grid starts at the first call (t = 0 here)
    assert cycles + t.skipped == pytest.approx(deadlines_passed, abs=1)
