"""``Mission``'s phase boundaries, computed once at construction, equal the sums they stand for, bit for bit, and
``reference`` shifts a scenario's reference by ``ground`` keeping its other fields."""

from __future__ import annotations

import random

import pytest

from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario


def _phase_by_sums(m: Mission, t: float) -> str:
    """The phase as the mission's definition reads, each boundary summed where it is used."""
    t_scenario = m.takeoff + m.settle
    duration = t_scenario + m.scenario.duration + m.settle + m.land
    for end, name in ((m.takeoff, "takeoff"), (t_scenario, "settle"), (t_scenario + m.scenario.duration, "scenario"),
                      (duration - m.land, "return"), (duration, "land")):  # fmt: skip
        if t < end:
            return name
    return "done"


@pytest.mark.parametrize("seed", range(5))
def test_phase_equals_the_sums(seed: int) -> None:
    rng = random.Random(seed)
    m = Mission(make_scenario("hover", duration=rng.uniform(0.1, 7.3)), takeoff=rng.uniform(0.1, 3.3),
                settle=rng.uniform(0.0, 1.7), land=rng.uniform(0.1, 2.9))  # fmt: skip
    assert m.t_scenario == m.takeoff + m.settle
    assert m.duration == m.takeoff + m.settle + m.scenario.duration + m.settle + m.land
    d = m.duration
    ts = [rng.uniform(-1.0, d + 1.0) for _ in range(500)]
    ts += [m.takeoff, m.t_scenario, m.t_scenario + m.scenario.duration, d - m.land, d]  # the boundaries themselves
    for t in ts:
        assert m.phase(t) == _phase_by_sums(m, t), t


def test_scenario_reference_is_shifted_by_ground_and_keeps_the_rest() -> None:
    scenario = make_scenario("step", dx=2.0)
    m = Mission(scenario, ground=(1.0, -2.0, 0.5), takeoff=1.0, settle=0.5)
    t = m.t_scenario + 0.3 * scenario.duration
    r, s = m.reference(t), scenario.reference(t - m.t_scenario)
    assert r.p == (s.p[0] + 1.0, s.p[1] - 2.0, s.p[2] + 0.5)
    assert r[1:] == s[1:]
    assert Mission(scenario) == Mission(scenario)  # the cached boundaries take no part in equality
