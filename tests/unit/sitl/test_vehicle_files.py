"""The SITL's vehicle files: the shipped configs load with Table I's and SIH's values, the plus and x layouts,
unknown keys and bad values fail naming the file and the key, the tables left to other roles, custom layouts,
the thrust curve."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sitl.config import SimParams, VehicleParams, load_vehicle
from sitl.dynamics import Vehicle, thrust_from_command
from tiltlink.wire.vehicle_config import ConfigError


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
