"""Vehicle config files: the shipped ones load, bad ones fail with one message naming the file and the key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.harness.paths import ROOT
from tiltlink.control.config import ConfigError, load_config, parse_config

GOOD = (ROOT / "configs" / "hummingbird.toml").read_text()


def test_hummingbird_is_table_one():
    cfg = load_config(ROOT / "configs" / "hummingbird.toml")
    g = cfg.geometry
    assert (cfg.mass, cfg.inertia) == (0.523, (2.3e-3, 2.3e-3, 4.6e-3))
    assert (g.layout, g.u_min, g.u_max, g.kappa, g.arm_length) == ("plus", 0.2, 3.4, 0.016, 0.17)
    l, k = 0.17, 0.016
    np.testing.assert_allclose(g.B, [[1, 1, 1, 1], [0, l, 0, -l], [-l, 0, l, 0], [k, -k, k, -k]])  # eq. (9)
    np.testing.assert_allclose(np.array(g.B) @ np.array(g.B_inv), np.eye(4), atol=1e-12)  # (40)
    assert cfg.position.sigma_xy == 0.35 and cfg.position.zeta_z == 0.8
    assert cfg.hover_thrust == pytest.approx(5.13, abs=0.01)
    assert cfg.text.startswith("#") and cfg.path.endswith("hummingbird.toml")


def test_sih_quadx_is_an_x_layout_in_px4_order():
    cfg = load_config(ROOT / "configs" / "sih_quadx.toml")
    g = cfg.geometry
    a = 0.2  # SIH_L_ROLL = SIH_L_PITCH: the moment arm per axis; 0.283 m centre to rotor
    assert g.layout == "x"
    np.testing.assert_allclose(g.positions, [(a, -a), (-a, a), (a, a), (-a, -a)])
    assert g.arm_length == pytest.approx(0.2 * math.sqrt(2.0))
    assert g.spin == (-1, -1, 1, 1)  # front-right and rear-left spin counter-clockwise
    assert cfg.attitude.kp_xy == pytest.approx(2 * 0.025 / 0.1**2)  # (37) from sigma_xy


def replaced(old: str, new: str) -> str:
    assert old in GOOD
    return GOOD.replace(old, new)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (replaced("mass = 0.523", ""), "vehicle.mass"),
        (replaced("mass = 0.523", 'mass = "heavy"'), "vehicle.mass"),
        (replaced("u_min = 0.2", "u_min = 3.4"), "rotors.u_min"),
        (replaced("inertia = [2.3e-3, 2.3e-3, 4.6e-3]", "inertia = [2.3e-3, 0.0, 4.6e-3]"), "vehicle.inertia"),
        (replaced("inertia = [2.3e-3, 2.3e-3, 4.6e-3]", "inertia = [2.3e-3, 4.6e-3]"), "vehicle.inertia"),
        (replaced("kappa = 0.016", "kappa = 0.016\nkapa = 1.0"), "rotors.kapa"),
        (replaced('layout = "plus"', 'layout = "hexa"'), "rotors.layout"),
        (replaced("kp_xy = 3.286", "kp_xy = -3.286"), "attitude.kp_xy"),
        (replaced("kp_xy = 3.286", "kp_xy = 3.286\nsigma_xy = 0.1"), "attitude"),
        (replaced("[position]", "[positon]"), "positon"),
        (replaced("u_max = 3.4", "u_max = 1.0"), "rotors.u_max"),
        ("mass = = 1", "not valid TOML"),
    ],
)
def test_bad_files_name_the_file_and_the_key(tmp_path, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg
    assert "\n" not in msg


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


def test_custom_layout():
    text = replaced(
        'layout = "plus"',
        'layout = "custom"\npositions = [[0.2, 0.0], [0.0, 0.15], [-0.2, 0.0], '
        '[0.0, -0.15]]\nspin = ["cw", "ccw", "cw", "ccw"]',
    )
    cfg = parse_config(text, "custom.toml")
    assert cfg.geometry.positions[1] == (0.0, 0.15) and cfg.geometry.spin == (1, -1, 1, -1)
    with pytest.raises(ConfigError, match=r"rotors\.spin"):
        parse_config(text.replace('"ccw", "cw", "ccw"]', '"up", "cw", "ccw"]'), "custom.toml")
