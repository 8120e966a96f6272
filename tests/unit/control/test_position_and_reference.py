"""Position loop (48)-(52), scenarios, mission phases, and the pure controller step."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from tiltlink.control import quat
from tiltlink.control.config import load_config
from tiltlink.control.controller import (
    Controller,
    ControllerOptions,
    ControlOutput,
    VehicleState,
    is_valid_state,
)
from tiltlink.control.flip import Flip
from tiltlink.control.mission import Mission
from tiltlink.control.position import collective_thrust, commanded_acceleration, desired_attitude
from tiltlink.control.reference import Reference
from tiltlink.control.scenarios import FIG4_ERROR, make_scenario

CFG = load_config("configs/hummingbird.toml")


def test_commanded_acceleration_is_48_solved_for_pdd():
    s, z = 0.35, 0.95
    acc = commanded_acceleration((0, 0, 0), (0.1, 0, 0), (2.0, 0, 0), (0, 0, 0), (0.5, 0, 0), s, z, 0.25, 0.8)
    assert acc[0] == pytest.approx(0.5 + 2 * z / s * (-0.1) + 2.0 / s**2)
    assert acc[1] == 0.0 and acc[2] == 0.0


def test_thrust_49_and_attitude_50_52():
    a = (3.0, -1.0, 2.0)
    q_d = desired_attitude(a, 0.6, 9.81)
    z_axis = quat.rotate_inv(q_d, (0.0, 0.0, 1.0))
    want = np.array([3.0, -1.0, 11.81]) / np.linalg.norm([3.0, -1.0, 11.81])
    np.testing.assert_allclose(z_axis, want, atol=1e-12)  # thrust axis along p̈ + g e_z
    red = desired_attitude(a, 0.0, 9.81)
    np.testing.assert_allclose(q_d, quat.mul(quat.from_yaw(0.6), red), atol=1e-12)  # (52)
    assert red[3] == pytest.approx(0.0, abs=1e-15)  # (51): n_z = 0
    tilt = quat.from_axis_angle((1.0, 0.0, 0.0), math.radians(30))
    f = collective_thrust(tilt, (0.0, 0.0, 0.0), 0.523, 9.81)
    assert f == pytest.approx(0.523 * 9.81 / math.cos(math.radians(30)))  # (49)
    assert collective_thrust(quat.from_axis_angle((1, 0, 0), math.pi), (0, 0, 0), 1.0, 9.81) == 9.81 / 0.2
    assert collective_thrust(quat.IDENTITY, (0, 0, -20.0), 1.0, 9.81) == 0.0


def test_scenarios():
    step = make_scenario("step")
    assert step.reference(0.1).p == (2.0, 0.0, 1.5) and step.reference(0.1).yaw == pytest.approx(math.radians(135))
    assert make_scenario("step", dx=1.0, yaw_deg=0.0).reference(1.0).p[0] == 1.0
    r = make_scenario("reorient").reference(0.1)
    assert r.q_d == FIG4_ERROR and r.f is None
    with pytest.raises(ValueError, match="unknown scenario"):
        make_scenario("loop")
    with pytest.raises(ValueError, match="scenario step"):
        make_scenario("step", speed=3.0)


def test_flip_reference_is_consistent():
    flip = Flip()
    t_rot = flip.t0 + flip.t_up
    mid = flip.reference(t_rot + flip.t_rot / 2)
    assert mid.q_d is not None and mid.f == flip.f_rot
    # halfway through the rotation the vehicle is upside down
    assert quat.rotate_inv(mid.q_d, (0, 0, 1))[2] == pytest.approx(-1.0, abs=1e-6)
    # ω_d integrates to the attitude: compare a finite difference of q_d with (11)
    t, dt = t_rot + 0.1, 1e-6
    a, b = flip.reference(t), flip.reference(t + dt)
    dq = [(y - x) / dt for x, y in zip(a.q_d, b.q_d)]
    np.testing.assert_allclose(dq, quat.derivative(a.q_d, a.w_d), atol=1e-4)
    dw = [(y - x) / dt for x, y in zip(a.w_d, b.w_d)]
    np.testing.assert_allclose(dw, a.dw_d, atol=1e-3)
    # without the yaw rotation (case b) the nominal inputs are feasible but near the rotor limits
    plain = Flip(yaw_deg=0.0)
    g, jv = CFG.geometry, np.array(CFG.inertia)
    margin, peak = math.inf, 0.0
    for i in range(int(plain.t_rot / 1e-3)):
        r = plain.reference(t_rot + i * 1e-3)
        w = np.array(r.w_d)
        tau = jv * np.array(r.dw_d) - np.cross(jv * w, w)  # (12) solved for τ
        u = g.unmix((r.f, *tau))
        margin = min(margin, min(u) - g.u_min, g.u_max - max(u))
        peak = max(peak, max(u))
    assert margin >= 0.0 and peak > 0.6 * g.u_max


def test_trajectory_csv(tmp_path):
    path = tmp_path / "traj.csv"
    path.write_text("t,x,y,z,yaw\n0,0,0,1,0\n2,2,0,1,90\n")
    traj = make_scenario(str(path))
    assert traj.duration == 2.0
    r = traj.reference(1.0)
    assert r.p == (1.0, 0.0, 1.0) and r.v == (1.0, 0.0, 0.0) and r.yaw == pytest.approx(math.pi / 4)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y,z\n0,0,0,1\n")
    with pytest.raises(ValueError, match="yaw"):
        make_scenario(str(bad))
    bad.write_text("t,x,y,z,yaw\n1,0,0,1,0\n0,0,0,1,0\n")
    with pytest.raises(ValueError, match="time must increase"):
        make_scenario(str(bad))


def test_mission_phases_start_and_end_on_the_ground():
    m = Mission(make_scenario("hover"))
    assert [m.phase(t) for t in (0.0, 2.5, 4.0, 8.5, 10.0, 11.5)] == [
        "takeoff",
        "settle",
        "scenario",
        "return",
        "land",
        "done",
    ]
    assert m.reference(0.0).p == (0.0, 0.0, 0.0)
    assert m.reference(m.takeoff).p[2] == pytest.approx(1.0)
    assert m.reference(m.duration).p[2] == pytest.approx(-0.05)


# Two states/references far from equilibrium: every error term of the cascade is non-zero.
STATE_A = VehicleState(
    3.25,
    (0.4, -0.3, 1.2),
    (0.5, 0.2, -0.3),
    quat.normalize((0.93, 0.2, -0.25, 0.18)),
    (0.7, -0.4, 1.1),
)
REF_A = Reference((1.0, 0.5, 1.5), v=(0.2, 0.0, 0.1), a=(0.3, -0.1, 0.0), yaw=0.8, yaw_rate=0.3)
STATE_B = VehicleState(
    7.5,
    (-1.0, 2.0, 0.6),
    (-0.4, 0.9, 0.5),
    quat.normalize((0.5, -0.6, 0.3, 0.55)),
    (-2.0, 1.5, -0.6),
)
REF_B = Reference((0.0, 0.0, 1.0), q_d=FIG4_ERROR, w_d=(0.5, -0.2, 0.4), dw_d=(1.0, 2.0, -0.5))


def _snapshot(ctl: Controller) -> tuple[dict[str, int], bytes]:
    """Identity of every attribute and the pickled bytes of the whole object graph (config, gains, allocator)."""
    return {name: id(getattr(ctl, name)) for name in Controller.__slots__}, pickle.dumps(ctl)


@pytest.mark.parametrize("config", ["configs/hummingbird.toml", "configs/sih_quadx.toml"])
@pytest.mark.parametrize(
    "options",
    [
        ControllerOptions(),
        ControllerOptions(law="conventional"),
        ControllerOptions(allocation="clip"),
        ControllerOptions(allocation="px4", airmode=1),
        ControllerOptions(exact_decoupling=True),
        ControllerOptions(saturation=False),
    ],
    ids=["tilt", "conventional", "clip", "px4", "exact", "unsaturated"],
)
def test_controller_step_is_pure(config: str, options: ControllerOptions) -> None:
    """A, then B, then A again: A's two outputs are identical bit for bit and step changes nothing in ctl."""
    ctl = Controller(load_config(config), options)
    before = _snapshot(ctl)
    a1 = ctl.step(STATE_A, REF_A)
    b = ctl.step(STATE_B, REF_B)
    a2 = ctl.step(STATE_A, REF_A)
    assert _snapshot(ctl) == before  # no attribute rebound, nothing inside mutated
    # the states are really away from equilibrium (otherwise a stateful controller could still pass)
    assert a1.red_err > 0.1 and a1.yaw_err > 0.1 and max(abs(t) for t in a1.tau_des) > 0.01
    assert all(abs(x) > 1e-6 for x in a1.rates_sp)
    assert b.red_err != a1.red_err and b.tau_des != a1.tau_des and b.q_d != a1.q_d
    for name in ControlOutput._fields:
        x, y = getattr(a1, name), getattr(a2, name)
        assert type(x) is type(y) and x == y, name  # exact equality, field by field
    # and equal to a fresh controller's first step: nothing carried over from earlier calls
    assert Controller(load_config(config), options).step(STATE_A, REF_A) == a1


def test_controller_hovers_at_the_fixed_point():
    ctl = Controller(CFG)
    state = VehicleState(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), quat.IDENTITY, (0.0, 0.0, 0.0))
    a = ctl.step(state, Reference((0.0, 0.0, 1.0)))
    assert a.f == pytest.approx(CFG.hover_thrust) and a.tau == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(a.u, [CFG.hover_thrust / 4] * 4)
    assert a.red_err == 0.0 and a.yaw_err == 0.0
    assert is_valid_state(state) and not is_valid_state(state._replace(q=(1.0, 0.1, 0.0, 0.0)))
    assert not is_valid_state(state._replace(p=(math.nan, 0.0, 0.0)))


def test_controller_options():
    with pytest.raises(ValueError, match="unknown law"):
        ControllerOptions(law="lqr")
    state = VehicleState(0.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), quat.IDENTITY, (0.0, 0.0, 0.0))
    ref = Reference((0.0, 0.0, 1.0), q_d=FIG4_ERROR)
    free = Controller(CFG, ControllerOptions(saturation=False)).step(state, ref)
    assert max(abs(t) for t in free.tau) > 1.0  # about 1.6 N m demanded, nothing clipped
    sat = Controller(CFG).step(state, ref)
    assert sat.tilt_limited and all(0.2 <= u <= 3.4 for u in sat.u)
    tz0 = Controller(CFG, ControllerOptions(yaw_torque_zero=True, saturation=False)).step(state, ref)
    assert tz0.tau[2] == 0.0 and tz0.tau[:2] == free.tau[:2]
