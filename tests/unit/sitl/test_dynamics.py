"""The SITL's rigid body: eqs. (9)-(12) (free fall, hover, torque steps, conservation, yaw reaction), commands
clamped, substeps, ground contact, rotor lag, drag and wind, gusts, damping, determinism, RK4's order."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sitl.config import VehicleParams
from sitl.dynamics import State, Vehicle
from tests.harness.sitl_vehicles import airborne, hover_thrusts, rot


def asymmetric(p: VehicleParams) -> VehicleParams:
    """A copy with three different principal moments, so the gyroscopic term matters on every axis."""
    return dataclasses.replace(p, inertia=(0.01, 0.02, 0.03))


# -- eqs. (10)-(12) ------------------------------------------------------------------------------------------
def test_free_fall(hb: VehicleParams) -> None:
    v0 = np.array([1.0, -2.0, 3.0])
    q = np.array([0.9, 0.1, -0.3, 0.2])
    veh = airborne(hb, 100.0, v=v0, q=q / np.linalg.norm(q), w=[1.0, 2.0, -0.5])
    t = 2.0
    s = veh.step([0.0] * 4, t)
    expected = np.array([0.0, 0.0, 100.0]) + v0 * t - 0.5 * hb.gravity * t * t * np.array([0, 0, 1])
    np.testing.assert_allclose(s.p, expected, atol=1e-9)
    np.testing.assert_allclose(s.v, v0 - hb.gravity * t * np.array([0, 0, 1]), atol=1e-9)
    assert s.t == pytest.approx(t) and not veh.landed


@pytest.mark.parametrize("name", ["hb", "sih"])
def test_hover_equilibrium(name: str, request: pytest.FixtureRequest) -> None:
    p = request.getfixturevalue(name)
    veh = airborne(p, 10.0)
    u = hover_thrusts(veh)
    veh.state = dataclasses.replace(veh.state, u=u)  # rotors already spun up (matters with lag)
    s = veh.step(u, 5.0)
    np.testing.assert_allclose(s.p, [0.0, 0.0, 10.0], atol=1e-9)
    np.testing.assert_allclose(s.v, 0.0, atol=1e-9)
    np.testing.assert_allclose(s.q, [1.0, 0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.w, 0.0, atol=1e-12)


@pytest.mark.parametrize("tau", [(0.05, 0.0, 0.0), (0.0, -0.08, 0.0), (0.0, 0.0, 0.01)])
def test_torque_step_single_axis_gives_constant_acceleration(hb: VehicleParams, tau: tuple[float, ...]) -> None:
    veh = airborne(hb, 10.0)
    u = hover_thrusts(veh, tau)  # type: ignore[arg-type]
    t = 0.3
    s = veh.step(u, t)
    np.testing.assert_allclose(s.w, np.array(tau) / np.array(hb.inertia) * t, rtol=1e-12, atol=1e-12)


def test_torque_step_general_axis_initial_acceleration(hb: VehicleParams) -> None:
    p = asymmetric(hb)
    veh = airborne(p, 10.0)
    tau = np.array([0.02, -0.03, 0.004])
    dt = 1e-3
    s = veh.step(hover_thrusts(veh, tuple(tau)), dt)  # type: ignore[arg-type]
    # omega = J^-1 tau t + O(t^3) (the gyroscopic term is quadratic in omega)
    np.testing.assert_allclose(s.w / dt, tau / np.array(p.inertia), rtol=1e-5)


def test_torque_free_motion_conserves_momentum_and_energy(hb: VehicleParams) -> None:
    p = asymmetric(hb)
    j = np.array(p.inertia)
    w0 = np.array([3.0, -2.0, 5.0])  # tumbling about no principal axis
    veh = airborne(p, 1000.0, w=w0, v=[0.5, 0.0, 20.0])
    h0 = rot(veh.state.q) @ (j * w0)
    e0 = 0.5 * w0 @ (j * w0)
    m = p.mass
    et0 = 0.5 * m * veh.state.v @ veh.state.v + m * p.gravity * veh.state.p[2]
    s = veh.step([0.0] * 4, 5.0)
    h1 = rot(s.q) @ (j * s.w)
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-7
    assert abs(0.5 * s.w @ (j * s.w) - e0) / e0 < 1e-7
    et1 = 0.5 * m * s.v @ s.v + m * p.gravity * s.p[2]
    assert abs(et1 - et0) / et0 < 1e-12
    assert abs(np.linalg.norm(s.q) - 1.0) < 1e-14
    assert not np.allclose(s.w, w0, atol=0.1)  # it really tumbled


def test_yaw_reaction_sign(hb: VehicleParams) -> None:
    veh = airborne(hb, 10.0)
    u = hover_thrusts(veh) + np.array([0.1, 0.0, 0.1, 0.0])  # cw rotors 1 and 3 stronger
    s = veh.step(u, 0.1)
    assert s.w[2] > 0.0 and abs(s.w[0]) < 1e-12 and abs(s.w[1]) < 1e-12


def test_commands_are_clamped(hb: VehicleParams) -> None:
    veh = airborne(hb, 10.0)
    s = veh.step([float("nan"), -1.0, 0.05, 99.0], 0.001)
    np.testing.assert_array_equal(s.u, [0.0, 0.0, hb.u_min, hb.u_max])
    with pytest.raises(ValueError):
        veh.step([1.0, 1.0], 0.001)


def test_substeps_cover_dt_exactly(hb: VehicleParams) -> None:
    veh = airborne(hb, 10.0)
    s = veh.step([0.0] * 4, 0.0025)  # 2 full substeps and a half one
    assert s.t == pytest.approx(0.0025, abs=1e-15)
    assert s.p[2] == pytest.approx(10.0 - 0.5 * 9.81 * 0.0025**2, abs=1e-12)


# -- ground, lag, drag, wind -----------------------------------------------------------------------------------
def test_starts_landed_and_lifts_off_only_above_weight(hb: VehicleParams) -> None:
    veh = Vehicle(hb)
    assert veh.landed and np.all(veh.state.p == 0.0)
    u = hover_thrusts(veh)
    s = veh.step(u, 1.0)  # exactly the weight: stays on the ground
    assert veh.landed and s.p[2] == 0.0 and np.all(s.v == 0.0)
    s = veh.step(u * 1.05, 1.0)
    assert not veh.landed and s.p[2] > 0.1
    expected = 0.5 * (0.05 * hb.gravity) * 1.0**2
    assert s.p[2] == pytest.approx(expected, rel=1e-3)


def test_cannot_sink_and_touchdown_is_inelastic(hb: VehicleParams) -> None:
    veh = airborne(hb, 2.0, v=[1.0, 0.0, 0.0], w=[0.0, 3.0, 0.0])
    lowest = 2.0
    for _ in range(2000):
        s = veh.step([0.0] * 4, 0.001)
        lowest = min(lowest, s.p[2])
    assert veh.landed and lowest == 0.0
    np.testing.assert_array_equal(s.v, 0.0)
    np.testing.assert_array_equal(s.w, 0.0)
    assert s.q[1] == 0.0 and s.q[2] == 0.0  # levelled


def test_rotor_lag_first_order(sih: VehicleParams) -> None:
    veh = Vehicle(sih)
    tau = sih.time_constant
    s = veh.step([2.0] * 4, tau)  # 8 N < weight: stays landed, rotors spin up
    assert veh.landed
    np.testing.assert_allclose(s.u, 2.0 * (1.0 - math.exp(-1.0)), rtol=1e-12)


def test_lag_delays_the_response(sih: VehicleParams) -> None:
    fast = dataclasses.replace(sih, time_constant=0.0)
    a, b = airborne(sih, 10.0), airborne(fast, 10.0)
    u = [4.0] * 4
    za, zb = a.step(u, 0.2).p[2], b.step(u, 0.2).p[2]
    assert za < zb  # the lagged vehicle first sinks (rotors start at 0)


def test_linear_drag_terminal_velocity_and_wind(sih: VehicleParams) -> None:
    veh = airborne(sih, 1000.0)
    s = veh.step([0.0] * 4, 10.0)  # tau = m / c = 1 s: 10 time constants
    assert s.v[2] == pytest.approx(-sih.mass * sih.gravity / sih.sim.linear_drag, rel=1e-4)
    windy = dataclasses.replace(sih, sim=dataclasses.replace(sih.sim, wind=(3.0, -1.0, 0.0)))
    veh = airborne(windy, 50.0)
    u = hover_thrusts(veh)
    veh.state = dataclasses.replace(veh.state, u=u)
    s = veh.step(u, 10.0)
    np.testing.assert_allclose(s.v, [3.0, -1.0, 0.0], atol=1e-3)


def test_gusts_are_seeded(sih: VehicleParams) -> None:
    gusty = dataclasses.replace(sih, sim=dataclasses.replace(sih.sim, gust_amplitude=2.0, gust_period=1.5, seed=7))
    a = airborne(gusty, 50.0).step([2.4525] * 4, 1.0)
    b = airborne(gusty, 50.0).step([2.4525] * 4, 1.0)
    c = Vehicle(gusty, State(p=np.array([0.0, 0.0, 50.0])), seed=8).step([2.4525] * 4, 1.0)
    np.testing.assert_array_equal(a.v, b.v)
    assert np.linalg.norm(a.v[:2]) > 0.1 and not np.allclose(a.v, c.v)


def test_angular_damping_decay(sih: VehicleParams) -> None:
    veh = airborne(sih, 1000.0, w=[2.0, 0.0, 0.0])
    s = veh.step([0.0] * 4, 1.0)
    d, jx = sih.sim.angular_damping, sih.inertia[0]
    assert s.w[0] == pytest.approx(2.0 * math.exp(-d / jx * 1.0), rel=1e-9)


# -- determinism ---------------------------------------------------------------------------------------------
def test_same_commands_give_bit_identical_states(sih: VehicleParams) -> None:
    rng = np.random.default_rng(0)
    cmds = rng.uniform(0.0, 5.0, (3000, 4))

    def run() -> list[tuple[bytes, ...]]:
        veh = Vehicle(sih)
        out = []
        for c in cmds:
            s = veh.step(c, 0.001)
            out.append((s.p.tobytes(), s.v.tobytes(), s.q.tobytes(), s.w.tobytes(), s.u.tobytes()))
        return out

    a, b = run(), run()
    assert a == b
    assert any(x[0] != a[0][0] for x in a)  # it moved


def test_rk4_converges_at_fourth_order_with_lag_drag_and_torques(sih: VehicleParams) -> None:
    def final(rate: float) -> np.ndarray:
        p = dataclasses.replace(sih, sim=dataclasses.replace(sih.sim, physics_rate_hz=rate))
        veh = airborne(p, 50.0, w=[0.5, -0.3, 0.2])
        for k in range(100):  # 1 s of changing commands, held for 10 ms each
            veh.step([3.0 + math.sin(0.1 * k), 2.0, 2.5 + 0.5 * math.cos(0.2 * k), 2.2], 0.01)
        s = veh.state
        return np.concatenate([s.p, s.v, s.q, s.w])

    ref = final(3200.0)
    e1, e2 = np.abs(final(100.0) - ref).max(), np.abs(final(200.0) - ref).max()
    assert e2 < 1e-6
    assert 10.0 < e1 / e2 < 22.0  # halving the step cuts the error ~16x
