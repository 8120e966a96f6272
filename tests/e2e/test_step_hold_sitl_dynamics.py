"""The step and its hold in the project's own closed loop (SITL rigid body in process, SIH quad-x): the vehicle's
yaw gains settle the 135° yaw step within 5° by 1.5 s, and the integral removes the offset of the flights'
estimator errors with no overshoot on a perfect state."""

from __future__ import annotations

import dataclasses

import pytest

from tiltlink.control.laws import AttitudeGains
from tiltlink.control.position_integral import IntegralGains
from tiltlink.experiments.common import load
from tiltlink.experiments.step_hold import BASELINE, PERFECT, EstimatorError, fly_step

pytestmark = pytest.mark.e2e  # flies the closed loop for 6-11 simulated seconds per case


@pytest.fixture(scope="module")
def sih() -> tuple:
    return load("sih_quadx")


def test_the_yaw_settles_within_5_deg_by_1_5_s_and_stays(sih: tuple) -> None:
    cfg, params = sih
    r = fly_step(cfg, params, IntegralGains(), PERFECT, hold=3.0)  # time_below: the time after which it stays
    assert r.yaw_settle <= 1.5
    assert r.max_y <= 0.05


def test_the_earlier_yaw_time_constants_were_too_slow(sih: tuple) -> None:
    cfg, params = sih
    slow = dataclasses.replace(cfg, attitude=AttitudeGains.from_time_constants(cfg.inertia, 0.1, 0.9, 0.3, 1.0))
    assert fly_step(slow, params, IntegralGains(), PERFECT, hold=3.0).yaw_settle > 2.0


def test_the_integral_removes_the_flights_offset_where_the_pd_loop_keeps_it(sih: tuple) -> None:
    cfg, params = sih
    off = fly_step(cfg, params, None, EstimatorError())
    on = fly_step(cfg, params, IntegralGains(), EstimatorError())
    assert off.offset_7s > 0.18  # kp e = (kd - c/m) b + g δθ (the drag feed-forward's c/m): 0.22 m short
    assert abs(on.offset_7s) < 0.02 and on.overshoot < 0.03


def test_on_a_perfect_state_it_overshoots_less_than_the_plain_gated_integral(sih: tuple) -> None:
    cfg, params = sih
    ours = fly_step(cfg, params, IntegralGains(), PERFECT, hold=5.0)
    baseline = fly_step(cfg, params, BASELINE, PERFECT, hold=5.0)
    assert ours.overshoot < 0.02 < 0.05 < baseline.overshoot  # 0.002 m against 0.088 m
