"""The SITL's PX4 v1.13 mixer: PX4's quad-x and plus tables, the documented normalization, airmode, yaw giving way
before roll, the thrust curve."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.config import load_vehicle
from sitl.px4.mixer import Px4Mixer, command_from_relative_thrust
from tests.harness.paths import ROOT

SIH = ROOT / "configs" / "sih_quadx.toml"
HB = ROOT / "configs" / "hummingbird.toml"


# -- mixer --------------------------------------------------------------------------------------------------
def _mixer(path: Path) -> tuple[Px4Mixer, object]:
    v = load_vehicle(path)
    return Px4Mixer(v.positions, v.spin, v.kappa, v.u_max), v


def test_quad_x_and_plus_tables_are_px4s() -> None:
    mx, _ = _mixer(SIH)
    s = math.sqrt(0.5)
    quad_x = np.array([[-s, s, 1, 1], [s, -s, 1, 1], [s, s, -1, 1], [-s, -s, -1, 1]])
    np.testing.assert_allclose(mx.matrix, quad_x, atol=1e-12)
    mp, v = _mixer(HB)
    # hummingbird order: front cw, left ccw, rear cw, right ccw
    quad_plus = np.array([[0, 1, -1, 1], [1, 0, 1, 1], [0, -1, -1, 1], [-1, 0, 1, 1]])
    np.testing.assert_allclose(mp.matrix, quad_plus, atol=1e-12)
    np.testing.assert_allclose(mp.scales, [1 / (2 * v.arm_length)] * 2 + [1 / (4 * v.kappa), 0.25])


@settings(max_examples=60, deadline=None)
@given(tx=st.floats(-0.3, 0.3), ty=st.floats(-0.3, 0.3), tz=st.floats(-0.05, 0.05), f=st.floats(6.0, 14.0))
def test_documented_normalization_reproduces_the_wrench(tx: float, ty: float, tz: float, f: float) -> None:
    """roll = tau_x/(2 L T_max) ... : when no rotor saturates, the mixed thrusts give back the FRD wrench."""
    mx, v = _mixer(SIH)
    L, tmax, k = v.arm_length, v.u_max, v.kappa
    controls = np.array([tx / (2 * L * tmax), ty / (2 * L * tmax), tz / (4 * k * tmax), f / (4 * tmax)])
    # atol: hypothesis finds subnormal torques (5e-324), where one rounding is a 50 % relative difference
    np.testing.assert_allclose(mx.controls_from_wrench([tx, ty, tz, f]), controls, atol=1e-15)
    u = mx.mix(controls, airmode=2)
    if np.all(u > 1e-9) and np.all(u < 1 - 1e-9):
        np.testing.assert_allclose(mx.effectiveness @ (u * tmax), [tx, ty, tz, f], atol=1e-9)


def test_airmode0_reduces_thrust_to_keep_roll_at_full_throttle() -> None:
    mx, _ = _mixer(SIH)
    u = mx.mix(np.array([0.3, 0.0, 0.0, 0.95]), airmode=0)
    assert u.max() <= 1.0 + 1e-12 and u.min() >= 0.0
    roll_out = float(mx.effectiveness[0] @ u) * mx.scales[0]  # normalized roll delivered
    assert roll_out == pytest.approx(0.3, abs=1e-9)
    assert float(np.mean(u)) < 0.95  # thrust gave way


def test_airmode0_does_not_raise_thrust_but_airmode1_does() -> None:
    mx, _ = _mixer(SIH)
    c = np.array([0.4, 0.0, 0.0, 0.05])
    u0, u1 = mx.mix(c, airmode=0), mx.mix(c, airmode=1)
    assert float(np.mean(u0)) <= 0.05 + 1e-12
    assert float(np.mean(u1)) > 0.05
    roll1 = float(mx.effectiveness[0] @ u1) * mx.scales[0]
    roll0 = float(mx.effectiveness[0] @ u0) * mx.scales[0]
    assert roll1 == pytest.approx(0.4, abs=1e-9)
    assert roll0 < 0.4 - 1e-3


def test_yaw_gives_way_before_roll() -> None:
    mx, _ = _mixer(SIH)
    u = mx.mix(np.array([0.4, 0.0, 0.8, 0.5]), airmode=0)
    w = mx.effectiveness @ u * mx.scales / mx.u_max * mx.u_max  # normalized (roll, pitch, yaw, thrust)
    assert w[0] == pytest.approx(0.4, abs=1e-6)
    assert 0.0 < w[2] < 0.8


def test_thrust_curve_inverse() -> None:
    for f in (0.0, 0.3, 1.0):
        for rel in (0.0, 0.1, 0.5, 0.9, 1.0):
            c = command_from_relative_thrust(rel, f)
            assert f * c * c + (1 - f) * c == pytest.approx(rel, abs=1e-12)
