"""The safety gate and the timer schedule as pure objects: an injected clock, no sockets, no sleeps."""

from __future__ import annotations

import math

from tiltlink.bridge.safety import SafetyGate

IDLE = (0.0, 0.0, 0.0, 0.0)
A = (0.1, 0.2, 0.3, 0.5)
B = (0.4, 0.3, 0.2, 0.6)


def test_good_cycles_pass_and_become_the_last_safe_command():
    g = SafetyGate(0.2, IDLE)
    assert g.judge(0.0, A, None) is A and g.note is None and not g.held
    assert g.judge(0.01, B, None) is B and g.last is B


def test_bad_input_holds_the_last_safe_command_for_grace_then_stops():
    g = SafetyGate(0.2, IDLE)
    g.judge(0.0, A, None)
    assert g.judge(1.0, None, "attitude telemetry stale (80 ms old, limit 50 ms)") is A
    assert g.held and g.note is not None and "stale" in g.note and "holding the last safe command" in g.note
    assert g.judge(1.1, None, "attitude telemetry stale") is A and g.note is None  # said once, not every cycle
    assert g.judge(1.2, None, "attitude telemetry stale") is A  # exactly grace: still held
    assert g.judge(1.2001, None, "attitude telemetry stale") is None  # beyond grace: stop streaming
    assert "stale" in g.stop_message and "0.2 s" in g.stop_message and "failsafe" in g.stop_message
    assert g.judge(1.3, A, None) is None, "once stopped, a good cycle does not restart the stream"


def test_grace_counts_from_the_first_bad_cycle_of_a_run_and_restarts_after_recovery():
    g = SafetyGate(0.2, IDLE)
    g.judge(0.0, A, None)
    g.judge(0.15, None, "telemetry not finite")
    assert g.judge(0.2, B, None) is B and g.note == "telemetry valid again; control resumed"
    assert g.judge(0.3, None, "telemetry not finite") is B  # a new run of bad cycles: its own grace
    assert g.judge(0.45, None, "telemetry not finite") is B
    assert g.judge(0.51, None, "telemetry not finite") is None


def test_before_any_good_cycle_the_idle_command_is_held():
    g = SafetyGate(0.2, IDLE)
    assert g.judge(5.0, None, "no position telemetry yet") is IDLE


def test_a_non_finite_elapsed_time_stops_at_once():
    g = SafetyGate(0.2, IDLE)
    g.judge(0.0, A, None)
    assert g.judge(math.inf, None, "stale") is None  # the first bad cycle at an infinite clock


def test_non_finite_controller_output_is_bad_input_too():
    g = SafetyGate(0.05, IDLE)
    g.judge(0.0, A, None)
    assert g.judge(0.01, None, "controller output not finite") is A
    assert "controller output not finite" in (g.note or "")


def test_reset_forgets_the_stop_and_the_last_command():
    g = SafetyGate(0.1, IDLE)
    g.judge(0.0, A, None)
    g.judge(1.0, None, "stale")
    assert g.judge(2.0, None, "stale") is None
    g.reset(IDLE)
    assert g.judge(3.0, None, "no attitude telemetry yet") is IDLE and not g.stopped


def test_flight_statistics_keep_bounded_memory_and_percentiles_within_one_percent():
    import random

    from tiltlink.bridge.stats import Quantiles
    from tiltlink.log.stats import percentile

    rng = random.Random(1)
    xs = [rng.lognormvariate(math.log(50e-6), 0.6) for _ in range(20000)]
    q = Quantiles()
    size = len(q.counts)
    for x in xs:
        q.add(x)
    assert len(q.counts) == size and len(q) == 20000  # fixed memory however many samples
    for p in (1, 50, 90, 99, 99.9, 100):
        exact = percentile(xs, p)
        assert abs(q.percentile(p) / exact - 1.0) <= 0.01, p
    assert Quantiles().percentile(50) is None
    q.add(1e-9)
    q.add(1e6)  # out of range: counted in the edge bins
    assert len(q) == 20002 and q.percentile(100) == 1e6


def test_the_hold_is_made_once_from_the_last_good_command_and_its_attitude():
    made: list[tuple] = []

    def level(last: tuple, q: tuple) -> tuple:
        made.append((last, q))
        return (0.0, 0.0, 0.0, last[3], *q)

    q = (0.9, 0.0, 0.0, math.sqrt(1 - 0.81))
    g = SafetyGate(0.2, IDLE, level)
    g.judge(0.0, A, None, q)
    g.judge(0.01, None, "attitude telemetry stale", (1.0, 0.0, 0.0, 0.0))  # a stale cycle's q is not used
    held = g.judge(0.02, None, "attitude telemetry stale")
    assert held == (0.0, 0.0, 0.0, A[3], *q) and made == [(A, q)] and g.held
    assert g.note is None and g.judge(0.3, None, "attitude telemetry stale") is None
    g.reset(IDLE)
    g.judge(0.0, None, "attitude telemetry stale")
    assert g.judge(0.01, None, "x") == IDLE and len(made) == 1, "before any good cycle: the idle command"


def test_the_first_bad_cycle_says_a_level_attitude_is_held_when_the_hold_is_not_the_last_command():
    g = SafetyGate(0.2, IDLE, lambda last, q: (0.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0))
    g.judge(0.0, A, None, (1.0, 0.0, 0.0, 0.0))
    g.judge(0.01, None, "attitude telemetry stale")
    assert g.note is not None and "holding a level attitude" in g.note
