"""The SITL vehicle model: config loading, eqs. (9)-(12), ground, rotor lag, drag/wind, IMU, frames, batch form."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from sitl import hil, sensors
from sitl.autopilot.common import quat_ned, vec_ned
from sitl.batch import BatchState, VehicleBatch
from sitl.config import SimParams, VehicleParams, load_vehicle
from sitl.dynamics import State, Vehicle, thrust_from_command
from tests.harness.paths import ROOT
from tiltlink.wire.vehicle_config import ConfigError

HUMMINGBIRD = ROOT / "configs" / "hummingbird.toml"
SIH = ROOT / "configs" / "sih_quadx.toml"


@pytest.fixture(scope="module")
def hb() -> VehicleParams:
    return load_vehicle(HUMMINGBIRD)


@pytest.fixture(scope="module")
def sih() -> VehicleParams:
    return load_vehicle(SIH)


def asymmetric(p: VehicleParams) -> VehicleParams:
    """A copy with three different principal moments, so the gyroscopic term matters on every axis."""
    return dataclasses.replace(p, inertia=(0.01, 0.02, 0.03))


def airborne(p: VehicleParams, z: float = 100.0, **kw: object) -> Vehicle:
    s = State(p=np.array([0.0, 0.0, z]), u=np.zeros(p.n_rotors))
    for k, v in kw.items():
        setattr(s, k, np.asarray(v, dtype=float))
    return Vehicle(p, s)


def hover_thrusts(v: Vehicle, tau: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    p = v.params
    return np.linalg.solve(v.mixer(), [p.mass * p.gravity, *tau])


def rot(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# -- config --------------------------------------------------------------------------------------------------
def test_configs_load_with_table_i_and_sih_values(hb: VehicleParams, sih: VehicleParams) -> None:
    assert (hb.mass, hb.inertia, hb.kappa, hb.u_min, hb.u_max) == (0.523, (2.3e-3, 2.3e-3, 4.6e-3), 0.016, 0.2, 3.4)
    assert hb.sim == SimParams()
    assert (sih.time_constant, sih.sim.linear_drag, sih.sim.angular_damping) == (0.05, 1.0, 0.025)


def test_plus_layout_is_paper_eq_9(hb: VehicleParams) -> None:
    ell, k = 0.17, 0.016
    expected = [[1, 1, 1, 1], [0, ell, 0, -ell], [-ell, 0, ell, 0], [k, -k, k, -k]]
    np.testing.assert_allclose(Vehicle(hb).mixer(), expected, atol=1e-15)


def test_x_layout_matches_px4_quad_x_in_frd(sih: VehicleParams) -> None:
    # PX4 quad_x {roll, pitch, yaw} scales per output (FRD): FR ccw, RL ccw, FL cw, RR cw.
    px4 = np.array([[-1, 1, 1], [1, -1, 1], [1, 1, -1], [-1, -1, -1]], dtype=float)
    b = Vehicle(sih).mixer()
    frd = np.stack([b[1], -b[2], -b[3]], axis=1)  # tau FLU -> FRD: (x, -y, -z)
    np.testing.assert_allclose(np.sign(frd), px4)
    d = 0.2  # SIH_L_ROLL = SIH_L_PITCH: the moment arm per axis
    np.testing.assert_allclose(np.abs(frd[:, :2]), d)
    np.testing.assert_allclose(np.abs(frd[:, 2]), 0.02)


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "v.toml"
    p.write_text(text)
    return p


BASE = """
[vehicle]
mass = 1.0
inertia = [0.01, 0.01, 0.02]
[rotors]
layout = "plus"
arm_length = 0.2
u_min = 0.0
u_max = 5.0
kappa = 0.02
[attitude]
kp_xy = 3.0
[position]
sigma_xy = 0.5
"""


@pytest.mark.parametrize(
    ("table", "line"), [("vehicle", "colour = 1"), ("rotors", "prop_pitch = 4.5"), ("sim", "wnd = [1, 0, 0]")]
)
def test_unknown_key_fails_naming_file_and_key(tmp_path: Path, table: str, line: str) -> None:
    header = f"[{table}]\n"
    text = BASE.replace(header, header + line + "\n") if header in BASE else BASE + header + line + "\n"
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    key = line.split(" =")[0]
    assert str(path) in str(err.value)
    assert key in str(err.value)
    assert f"{table}.{key}" in str(err.value)


def test_base_loads_and_checks_but_does_not_use_tiltlink_tables(tmp_path: Path) -> None:
    p = load_vehicle(write(tmp_path, BASE))
    assert p.name == "v" and p.n_rotors == 4 and p.gravity == 9.81
    for bad, key in (("kp_xy = 3.0", "attitude.kp_xy"), ("sigma_xy = 0.5", "position.sigma_xy")):
        with pytest.raises(ConfigError, match=key):
            load_vehicle(write(tmp_path, BASE.replace(bad, bad.split(" =")[0] + " = 0.0")))
    with pytest.raises(ConfigError, match=r"attitude\.anything"):
        load_vehicle(write(tmp_path, BASE.replace("kp_xy = 3.0", "anything = 1")))


def test_sim_autopilot_table_is_left_to_the_autopilot_role(tmp_path: Path) -> None:
    text = BASE + "[sim]\nlinear_drag = 0.5\n[sim.autopilot]\nairmode = 2\n[sim.autopilot.rates]\nattitude = 50.0\n"
    p = load_vehicle(write(tmp_path, text))
    assert p.sim.linear_drag == 0.5
    with pytest.raises(ConfigError, match="autopilot"):
        load_vehicle(write(tmp_path, BASE + "[sim]\nautopilot = 3\n"))


def test_bad_values_fail_clearly(tmp_path: Path) -> None:
    for old, new, key in [
        ("mass = 1.0", "mass = -1.0", "mass"),
        ("u_max = 5.0", "u_max = 0.0", "u_max"),
        ('layout = "plus"', 'layout = "hexa"', "layout"),
        ("inertia = [0.01, 0.01, 0.02]", "inertia = [0.01, 0.01]", "inertia"),
    ]:
        with pytest.raises(ConfigError, match=key):
            load_vehicle(write(tmp_path, BASE.replace(old, new)))
    with pytest.raises(ConfigError, match="linear_drag"):
        load_vehicle(write(tmp_path, BASE + "[sim]\nwind = [3.0, 0.0, 0.0]\n"))
    with pytest.raises(ConfigError, match="gust_period"):
        load_vehicle(write(tmp_path, BASE + "[sim]\nlinear_drag = 1.0\ngust_amplitude = 1.0\n"))
    with pytest.raises(ConfigError, match="frobnicate"):
        load_vehicle(write(tmp_path, BASE + "[frobnicate]\na = 1\n"))


def test_custom_layout(tmp_path: Path) -> None:
    custom = 'layout = "custom"\npositions = [[0.3, 0.0], [-0.15, 0.26], [-0.15, -0.26]]\nspin = ["cw", "ccw", "cw"]'
    text = BASE.replace('layout = "plus"\narm_length = 0.2', custom)
    p = load_vehicle(write(tmp_path, text))
    assert p.n_rotors == 3 and p.spin == (1, -1, 1)
    b = Vehicle(p).mixer()
    np.testing.assert_allclose(b[:, 1], [1.0, 0.26, 0.15, -0.02])


# -- thrust curve ---------------------------------------------------------------------------------------------
def test_thrust_curve(hb: VehicleParams) -> None:
    assert thrust_from_command(float("nan"), hb) == 0.0
    assert thrust_from_command(0.0, hb) == 0.0
    assert thrust_from_command(-0.5, hb) == 0.0
    assert thrust_from_command(float("-inf"), hb) == 0.0
    assert thrust_from_command(1.7, hb) == hb.u_max
    assert thrust_from_command(float("inf"), hb) == hb.u_max
    assert thrust_from_command(0.5, hb) == pytest.approx(0.5 * 3.4)
    assert thrust_from_command(0.01, hb) == hb.u_min  # 0.034 N is below u_min: clamped up
    quad = dataclasses.replace(hb, thrust_model_factor=0.5)
    assert thrust_from_command(0.5, quad) == pytest.approx(3.4 * (0.5 * 0.25 + 0.5 * 0.5))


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


# -- IMU ----------------------------------------------------------------------------------------------------
def test_imu_at_rest_and_in_free_fall(hb: VehicleParams) -> None:
    acc, gyr = Vehicle(hb).imu()
    np.testing.assert_allclose(acc, [0.0, 0.0, hb.gravity])
    np.testing.assert_allclose(gyr, 0.0)
    veh = airborne(hb, 100.0, w=[0.1, 0.2, 0.3])
    veh.step([0.0] * 4, 0.01)
    acc, gyr = veh.imu()
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)  # free fall: weightless
    np.testing.assert_allclose(gyr, veh.state.w)


def test_imu_in_tilted_hover_reads_thrust_along_body_z(hb: VehicleParams) -> None:
    a = 0.3
    veh = airborne(hb, 100.0, q=[math.cos(a / 2), math.sin(a / 2), 0.0, 0.0])
    u = hover_thrusts(veh)
    veh.step(u, 0.001)
    acc, _ = veh.imu()
    np.testing.assert_allclose(acc, [0.0, 0.0, u.sum() / hb.mass], atol=1e-9)


def test_imu_noise_and_bias_are_seeded_with_the_configured_size(hb: VehicleParams) -> None:
    sim = dataclasses.replace(
        hb.sim, gyro_noise_density=0.01, accel_noise_density=0.1, gyro_bias=(0.01, 0.0, -0.02), seed=3
    )
    p = dataclasses.replace(hb, sim=sim)

    def record(seed: int | None) -> np.ndarray:
        veh = Vehicle(p, seed=seed)
        out = []
        for _ in range(4000):
            veh.step([0.0] * 4, 0.001)
            acc, gyr = veh.imu()
            out.append(np.concatenate([acc, gyr]))
        return np.array(out)

    a, b, c = record(None), record(None), record(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    sigma_g, sigma_a = 0.01 / math.sqrt(0.001), 0.1 / math.sqrt(0.001)
    np.testing.assert_allclose(a[:, 3:].std(axis=0), sigma_g, rtol=0.08)
    np.testing.assert_allclose(a[:, :3].std(axis=0), sigma_a, rtol=0.08)
    np.testing.assert_allclose(a[:, 3:].mean(axis=0), [0.01, 0.0, -0.02], atol=4 * sigma_g / math.sqrt(4000))
    np.testing.assert_allclose(a[:, :3].mean(axis=0), [0.0, 0.0, hb.gravity], atol=4 * sigma_a / math.sqrt(4000))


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


# -- frames and HIL messages -----------------------------------------------------------------------------
unit = st.floats(-1.0, 1.0, allow_nan=False)


@given(st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 0.01), st.tuples(unit, unit, unit))
@settings(max_examples=60, deadline=None)
def test_hil_frame_change_and_body_rotation(q: tuple[float, ...], v: tuple[float, ...]) -> None:
    qn = np.array(q) / np.linalg.norm(q)
    # against the change of basis built independently (180 deg about x), not the involution restated
    c = Rotation.from_rotvec([math.pi, 0.0, 0.0]).as_matrix()
    np.testing.assert_allclose(rot(quat_ned(qn)), c @ rot(qn) @ c.T, atol=1e-12)
    np.testing.assert_allclose(vec_ned(np.array(v)), c @ np.array(v), atol=1e-12)
    np.testing.assert_allclose(sensors.rotate_to_body(qn, v), rot(qn).T @ np.array(v), atol=1e-12)


def test_baro_is_the_standard_atmosphere() -> None:
    p0, t0 = sensors.baro_from_altitude(0.0)
    assert p0 == pytest.approx(1013.25) and t0 == pytest.approx(15.0)
    assert sensors.baro_from_altitude(1000.0)[0] == pytest.approx(898.75, abs=0.1)


def test_hil_messages_in_ned_frd(hb: VehicleParams) -> None:
    yaw = 0.7  # paper frame: counter-clockwise seen from above, i.e. towards west
    veh = airborne(hb, 10.0, q=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], v=[1.0, 2.0, -3.0])
    veh.state = dataclasses.replace(veh.state, w=np.array([0.1, 0.2, 0.3]))
    m = hil.hil_state_msg(veh, 123)
    qw, qx, qy, qz = m.attitude_quaternion
    ned_yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    assert ned_yaw == pytest.approx(-yaw, abs=1e-6)
    assert (m.rollspeed, m.pitchspeed, m.yawspeed) == pytest.approx((0.1, -0.2, -0.3))
    assert (m.vx, m.vy, m.vz) == (100, -200, 300)
    assert m.alt == round((488.0 + 10.0) * 1000) and m.lat == round(47.397742e7)
    assert m.zacc == pytest.approx(hb.gravity * 1000, abs=1)  # falling (rotors off): +g down in FRD
    s = hil.hil_sensor_msg(Vehicle(hb), 0)
    assert (s.xacc, s.yacc, s.zacc) == pytest.approx((0.0, 0.0, -hb.gravity))
    assert s.fields_updated & 0x1FFF == hil.SENSOR_FIELDS
    assert s.zmag > 0.3  # field points down in the northern hemisphere


def test_decode_controls(hb: VehicleParams) -> None:
    c = hil.decode_controls([0.5, float("nan"), 1.5, -0.2] + [0.0] * 12, 129, hb)
    assert c.thrusts == pytest.approx((1.7, 0.0, 3.4, 0.0)) and c.armed
    assert (c.non_finite, c.out_of_range) == (1, 2)
    c = hil.decode_controls([0.5] * 16, 1, hb)
    assert c.thrusts == (0.0,) * 4 and not c.armed


# -- batch form ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["hb", "sih"])
def test_batch_matches_single_vehicle(name: str, request: pytest.FixtureRequest) -> None:
    p0 = request.getfixturevalue(name)
    rng = np.random.default_rng(5)
    params = [dataclasses.replace(p0, mass=p0.mass * (1 + 0.2 * rng.uniform(-1, 1))) for _ in range(6)]
    n = len(params)
    st0 = BatchState.hover_at(n, 4, 5.0)
    st0.v = rng.normal(size=(n, 3))
    st0.w = rng.normal(size=(n, 3))
    q = rng.normal(size=(n, 4))
    st0.q = q / np.linalg.norm(q, axis=1)[:, None]
    st0.p[0, 2] = 0.0  # one on the ground
    batch = VehicleBatch(params, state=st0)
    singles = [Vehicle(params[i], State(st0.p[i], st0.v[i], st0.q[i], st0.w[i], st0.u[i])) for i in range(n)]
    for _ in range(400):
        u = rng.uniform(0.0, 1.1 * p0.u_max, (n, 4))
        batch.advance(u, 0.002)
        for i, v in enumerate(singles):
            v.advance(u[i], 0.002)
    bs = batch.state
    for i, v in enumerate(singles):
        s = v.state
        np.testing.assert_allclose(bs.p[i], s.p, atol=1e-9)
        np.testing.assert_allclose(bs.q[i], s.q, atol=1e-9)
        np.testing.assert_allclose(bs.w[i], s.w, atol=1e-9)
        np.testing.assert_allclose(bs.u[i], s.u, atol=1e-12)
        assert bs.landed[i] == v.landed
    acc, gyr = batch.imu()
    for i, v in enumerate(singles):
        a1, g1 = v.imu()
        np.testing.assert_allclose(acc[i], a1, atol=1e-9)
        np.testing.assert_allclose(gyr[i], g1, atol=1e-9)


def test_batch_free_fall_hover_and_ground(hb: VehicleParams) -> None:
    n = 3
    st0 = BatchState.hover_at(n, 4, 10.0)
    st0.p[2, 2] = 0.0
    batch = VehicleBatch(hb, n, state=st0)
    u_hover = hover_thrusts(Vehicle(hb))
    cmds = np.stack([np.zeros(4), u_hover, u_hover])
    st1 = batch.step(cmds, 1.0)
    assert st1.p[0, 2] == pytest.approx(10.0 - 0.5 * hb.gravity, abs=1e-9)  # falling
    assert st1.p[1, 2] == pytest.approx(10.0, abs=1e-9)  # hovering
    assert st1.p[2, 2] == 0.0 and st1.landed[2]  # weight exactly balanced on the ground: stays
    st2 = batch.step(cmds, 2.0)
    assert st2.landed[0] and st2.p[0, 2] == 0.0 and np.all(st2.v[0] == 0.0)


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
