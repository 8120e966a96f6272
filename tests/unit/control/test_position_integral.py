"""The position loop's integral action (beyond the paper): the pure update's gates, clamp and resets, and a pure
closed loop in which it removes the offset a biased velocity estimate leaves (and without it the offset stays)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from tiltlink.control import quat
from tiltlink.control.config import VehicleConfig, load_config, parse_config
from tiltlink.control.controller import Controller, ControllerOptions, PositionIntegral, VehicleState
from tiltlink.control.position_integral import IntegralGains, update_integral
from tiltlink.control.reference import Reference
from tiltlink.data import CONFIGS_DIR
from tiltlink.wire.vehicle_config import ConfigError

G = IntegralGains()
H = (0.5, 0.5, 0.5)  # [s] look-ahead horizon per axis
REST = (0.0, 0.0, 0.0)
P_D = (1.0, 0.0, 0.0)


Vec = tuple[float, float, float]


def run_still(
    s: PositionIntegral, p: Vec, seconds: float, g: IntegralGains = G, p_d: Vec = P_D, v_d: Vec = REST
) -> PositionIntegral:
    """The vehicle held still at ``p`` for ``seconds``, the reference at ``p_d``."""
    t0, dt = (s.t if math.isfinite(s.t) else 0.0), 0.01
    for k in range(round(seconds / dt)):
        s = update_integral(s, g, H, t0 + (k + 1) * dt, p, REST, p_d, v_d, REST)
    return s


def test_first_state_only_anchors() -> None:
    s = update_integral(PositionIntegral(), G, H, 3.0, (0.9, 0.0, 0.0), REST, P_D, REST, REST)
    assert s.i == REST and s.p == (0.9, 0.0, 0.0) and s.t == 3.0


def test_integrates_the_error_over_t_i_when_still_and_near() -> None:
    s = run_still(update_integral(PositionIntegral(), G, H, 0.0, (0.9, 0.0, 0.0), REST, P_D, REST, REST),
                  (0.9, 0.0, 0.0), 1.0)  # fmt: skip
    assert s.i[0] == pytest.approx(0.1 * 1.0 / G.time, rel=1e-9)  # e = 0.1 m for 1 s over T_i
    assert s.i[1] == s.i[2] == 0.0


def test_clamped_at_the_limit() -> None:
    g = dataclasses.replace(G, zone=10.0, limit=0.3)
    s = run_still(update_integral(PositionIntegral(), g, H, 0.0, REST, REST, P_D, REST, REST), REST, 20.0, g)
    assert s.i[0] == 0.3


def test_zone_gate_holds_an_axis_far_from_its_target() -> None:
    s0 = PositionIntegral(i=(0.05, 0.0, 0.0), p=(0.0, 0.0, 0.0), t=0.0)
    s = run_still(s0, (0.0, 0.0, 0.0), 2.0)  # |e| = 1 m > zone 0.5 m
    assert s.i == s0.i


def test_speed_gate_holds_while_the_position_moves() -> None:
    s = PositionIntegral(i=(0.05, 0.0, 0.0), rate=(0.5, 0.0, 0.0), p=(0.8, 0.0, 0.0), t=0.0)
    for k in range(30):  # moving at 0.5 m/s (> speed 0.3 m/s) toward the target, 0.15 m .. 0.05 m away
        s = update_integral(s, G, H, (k + 1) * 0.01, (0.8 + 0.005 * (k + 1), 0.0, 0.0), REST, P_D, REST, REST)
    assert s.i[0] == 0.05 and s.rate[0] == pytest.approx(0.5)


def test_a_moving_reference_holds_the_integral() -> None:
    s0 = PositionIntegral(i=(0.05, 0.0, 0.0), p=(0.9, 0.0, 0.0), t=0.0)
    assert run_still(s0, (0.9, 0.0, 0.0), 1.0, v_d=(0.5, 0.0, 0.0)).i == s0.i


def test_a_reference_jump_keeps_what_was_learned() -> None:
    s0 = PositionIntegral(i=(0.2, 0.0, 0.0), p=(0.9, 0.0, 0.0), t=0.0)
    s = run_still(s0, (0.9, 0.0, 0.0), 1.0, p_d=(3.0, 0.0, 0.0))  # the set point jumped 2 m away: held, not reset
    assert s.i == s0.i


@pytest.mark.parametrize("t_next", [0.5, -1.0, 0.0])  # a gap beyond max_gap, time backwards, the same time
def test_time_gaps_integrate_nothing_and_re_anchor(t_next: float) -> None:
    s0 = PositionIntegral(i=(0.1, 0.0, 0.0), bias=(0.2, 0.0, 0.0), p=(0.9, 0.0, 0.0), t=0.0)
    s = update_integral(s0, G, H, t_next, (0.5, 0.0, 0.0), (1.0, 0.0, 0.0), P_D, REST, REST)
    assert (s.i, s.bias, s.rate) == (s0.i, s0.bias, s0.rate)
    assert s.p == (0.5, 0.0, 0.0) and s.t == t_next


def test_bias_observer_finds_a_velocity_estimate_that_moves_while_the_position_does_not() -> None:
    s = PositionIntegral(p=(0.0, 0.0, 0.0), t=0.0)
    for k in range(600):
        s = update_integral(s, G, H, (k + 1) * 0.01, REST, (0.22, 0.0, -0.1), REST, REST, REST)
    assert s.bias == pytest.approx((0.22, 0.0, -0.1), abs=1e-3)


def test_bias_observer_stays_zero_on_a_consistent_estimate() -> None:
    s = PositionIntegral(p=(0.0, 0.0, 0.0), t=0.0)
    for k in range(300):  # moving at 1 m/s, the position telemetry held for 3 cycles at a time
        t = (k + 1) * 0.01
        s = update_integral(s, G, H, t, (0.03 * ((k + 1) // 3), 0.0, 0.0), (1.0, 0.0, 0.0), REST, REST, REST)
    assert abs(s.bias[0]) < 0.02


# --- through the controller, in a pure closed loop ---------------------------------------------------------------
SIH = load_config(CONFIGS_DIR / "sih_quadx.toml")
PLANT_DRAG = 1.0  # [N/(m/s)] the SIH quad-x's drag, sih_quadx.toml [sim] linear_drag (the loop feeds it forward)


def fly(config: VehicleConfig, options: ControllerOptions, bias: float, seconds: float, p_d: float = 0.0,
        dt: float = 0.005) -> tuple[list[float], PositionIntegral | None]:  # fmt: skip
    """A point mass with the SIH quad-x's drag whose attitude follows q_d at once, the controller seeing its
    velocity + ``bias`` along x; reference at rest at x = ``p_d``. Returns the true x every step and the final
    integrator."""
    ctrl = Controller(config, options)
    p, v, q = [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], quat.IDENTITY
    integ = None
    xs = []
    ref = Reference((p_d, 0.0, 1.0))
    for k in range(round(seconds / dt)):
        est = VehicleState(k * dt, tuple(p), (v[0] + bias, v[1], v[2]), q, (0.0, 0.0, 0.0))  # type: ignore[arg-type]
        out = ctrl.step(est, ref, integ)
        integ = out.integral
        q = out.q_d
        thrust_axis = quat.rotate_inv(q, (0.0, 0.0, 1.0))
        acc = [out.f / config.mass * a for a in thrust_axis]
        acc[2] -= config.gravity
        for j in range(3):
            acc[j] -= PLANT_DRAG / config.mass * v[j]
            v[j] += acc[j] * dt
            p[j] += v[j] * dt
        xs.append(p[0])
    return xs, integ


def test_without_the_integral_a_velocity_bias_holds_the_vehicle_off_its_set_point() -> None:
    xs, integ = fly(SIH, ControllerOptions(), 0.22, 12.0)
    pg = SIH.position
    kd = 2.0 * pg.zeta_xy / pg.sigma_xy - pg.linear_drag / SIH.mass  # (48)'s damping less the drag feed-forward
    expected = -kd * 0.22 * pg.sigma_xy**2  # kp e = kd b: 0.158 m short
    assert integ is None
    assert xs[-1] == pytest.approx(expected, abs=0.005)


@pytest.mark.parametrize("gains", [IntegralGains(), IntegralGains(bias_time=0.0)], ids=["default", "integral-only"])
def test_the_integral_removes_the_offset_of_a_velocity_bias(gains: IntegralGains) -> None:
    cfg = dataclasses.replace(SIH, position=dataclasses.replace(SIH.position, integral=gains))
    xs, integ = fly(cfg, ControllerOptions(position_integral=True), 0.22, 12.0)
    assert integ is not None
    assert abs(xs[-1]) < 0.01


def test_on_a_perfect_state_the_step_does_not_overshoot() -> None:
    xs, _ = fly(SIH, ControllerOptions(position_integral=True), 0.0, 10.0, p_d=2.0)
    plain_pi = IntegralGains(time=2.0, speed=math.inf, lead=0.0, bias_time=0.0)  # the baseline
    cfg = dataclasses.replace(SIH, position=dataclasses.replace(SIH.position, integral=plain_pi))
    xs_pi, _ = fly(cfg, ControllerOptions(position_integral=True), 0.0, 10.0, p_d=2.0)
    assert max(xs) - 2.0 < 0.01
    assert max(xs_pi) - 2.0 > 0.05  # without the gates and the look-ahead the same loop overshoots
    assert abs(xs[-1] - 2.0) < 0.005


def test_off_the_step_is_the_papers_and_ignores_an_integrator_passed_in() -> None:
    ctrl = Controller(SIH)
    st = VehicleState(1.0, (0.1, 0.2, 1.0), (0.3, 0.0, 0.0), quat.IDENTITY, (0.0, 0.0, 0.0))
    ref = Reference((1.0, 0.0, 1.0))
    busy = PositionIntegral(i=(0.4, 0.0, 0.0), bias=(0.2, 0.0, 0.0), p=(0.1, 0.2, 1.0), t=0.99)
    assert ctrl.step(st, ref, busy) == ctrl.step(st, ref)
    assert ctrl.step(st, ref).integral is None
    on = Controller(SIH, ControllerOptions(position_integral=True)).step(st, ref, busy)
    assert on.integral is not None and on.q_d != ctrl.step(st, ref).q_d


def test_config_reads_the_integral_keys_and_checks_their_limits() -> None:
    text = (CONFIGS_DIR / "sih_quadx.toml").read_text()
    cfg = parse_config(text.replace("[position]\n", "[position]\nintegral_time = 3.0\nintegral_bias_time = 0.0\n"))
    assert cfg.position.integral == IntegralGains(time=3.0, bias_time=0.0)
    assert SIH.position.integral == IntegralGains()
    with pytest.raises(ConfigError, match=r"position\.integral_time"):
        parse_config(text.replace("[position]\n", "[position]\nintegral_time = 0.0\n"))
