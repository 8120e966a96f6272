"""The way back onto the mission after a loss (``Reentry``): it starts where the vehicle is, at rest, ends on
the mission's reference, and has no jump in between (position, velocity and yaw continuous)."""

from __future__ import annotations

import math

import pytest

from tiltlink.control.mission import Mission
from tiltlink.control.reentry import MIN_DURATION, Reentry
from tiltlink.control.reference import Reference
from tiltlink.control.scenarios import make_scenario

MISSION = Mission(make_scenario("step", dx=2.0), takeoff=1.0)


def _ref(t: float) -> Reference:
    return MISSION.reference(t)


def test_starts_at_the_vehicle_at_rest_and_ends_on_the_mission() -> None:
    p0, t0 = (3.0, -1.0, 0.4), 2.5
    r = Reentry(p0, 1.0, t0, Reentry.duration_for(p0, _ref(t0).p))
    start = r.blend(t0, _ref(t0))
    assert start.p == pytest.approx(p0) and start.v == pytest.approx((0.0, 0.0, 0.0)) and start.yaw == 1.0
    end_t = t0 + r.duration
    assert r.blend(end_t, _ref(end_t)) == _ref(end_t)
    assert r.done(end_t) and not r.done(end_t - 1e-3)


def test_no_jumps_on_the_way() -> None:
    p0, t0 = (3.0, -1.0, 0.4), 2.5
    r = Reentry(p0, 3.0, t0, Reentry.duration_for(p0, _ref(t0).p))
    dt = 1e-3
    prev = r.blend(t0, _ref(t0))
    t = t0
    while t < t0 + r.duration + 0.5:
        t += dt
        cur = r.blend(t, _ref(t))
        assert math.dist(cur.p, prev.p) < 5.0 * dt  # m: under 5 m/s everywhere
        assert math.dist(cur.v, prev.v) < 20.0 * dt  # m/s: bounded acceleration
        assert abs(math.remainder(cur.yaw - prev.yaw, 2 * math.pi)) < 5.0 * dt
        prev = cur


def test_the_way_back_takes_longer_from_further() -> None:
    assert Reentry.duration_for((0.0, 0.0, 1.0), (0.0, 0.0, 1.2)) == MIN_DURATION
    assert Reentry.duration_for((0.0, 0.0, 1.0), (5.0, 0.0, 1.0)) == pytest.approx(5.0)
