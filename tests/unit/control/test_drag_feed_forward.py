"""The position loop's linear-drag feed-forward (beyond the paper): ``[position] linear_drag`` c of the vehicle
file adds (c/m) v to (48)'s commanded acceleration, so a vehicle with drag -c v closes (48) as written."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tests.harness.paths import ROOT
from tiltlink.control import quat
from tiltlink.control.config import ConfigError, PositionGains, load_config, parse_config
from tiltlink.control.controller import Controller, VehicleState
from tiltlink.control.position import commanded_acceleration
from tiltlink.control.reference import Reference

SIH = load_config(ROOT / "configs" / "sih_quadx.toml")
HUMMINGBIRD = load_config(ROOT / "configs" / "hummingbird.toml")


def test_the_vehicle_files_give_the_drag_the_loop_feeds_forward():
    assert SIH.position.linear_drag == 1.0  # PX4's SIH_KDV, the SITL's [sim] linear_drag
    assert HUMMINGBIRD.position.linear_drag == 0.0  # the paper's vehicle: (48) exactly
    text = (ROOT / "configs" / "hummingbird.toml").read_text()
    with pytest.raises(ConfigError, match=r"position\.linear_drag"):
        parse_config(text.replace("[position]\n", "[position]\nlinear_drag = -1.0\n"))


def test_the_feed_forward_adds_drag_times_velocity_and_zero_drag_is_48():
    v = (0.7, -0.4, 0.2)
    args = ((0, 0, 0), v, (2.0, 0.0, 1.0), (0.1, 0.0, 0.0), (0.0, 0.3, 0.0), 0.6, 0.9, 0.4, 0.9)
    plain = commanded_acceleration(*args)
    assert commanded_acceleration(*args, 0.0) == plain
    np.testing.assert_allclose(np.subtract(commanded_acceleration(*args, 1.5), plain), 1.5 * np.array(v), atol=1e-12)


def _rise_time(pg: PositionGains, mass: float, drag: float, dx: float = 2.0, dt: float = 1e-3) -> float:
    """[s] to 95 % of an x step for a point mass with drag -drag v [N] under (48) with the config's feed-forward
    (the attitude follows at once)."""
    p, v = 0.0, 0.0
    for k in range(10_000):
        a = commanded_acceleration((p, 0, 0), (v, 0, 0), (dx, 0, 0), (0, 0, 0), (0, 0, 0), pg.sigma_xy, pg.zeta_xy,
                                   pg.sigma_z, pg.zeta_z, pg.linear_drag / mass)[0]  # fmt: skip
        v += dt * (a - drag / mass * v)
        p += dt * v
        if p >= 0.95 * dx:
            return (k + 1) * dt
    return float("inf")


def test_with_the_feed_forward_a_dragged_vehicle_rises_as_48_promises():
    pg = SIH.position
    plain = dataclasses.replace(pg, linear_drag=0.0)
    ideal = _rise_time(plain, SIH.mass, 0.0)  # (48) on a drag-free plant: sigma 0.6 s, zeta 0.9
    assert ideal < 2.5
    assert _rise_time(pg, SIH.mass, 1.0) == pytest.approx(ideal, abs=1e-3)
    assert _rise_time(plain, SIH.mass, 1.0) > 3.3  # unmodelled, the drag adds c/m to the damping: zeta 1.2


def test_the_controller_tilts_against_the_drag_of_its_config():
    moving = VehicleState(0.0, (2.0, 0.0, 1.5), (1.0, 0.0, 0.0), quat.IDENTITY, (0.0, 0.0, 0.0))
    ref = Reference(p=(2.0, 0.0, 1.5))

    def thrust_axis_x(cfg: object) -> float:
        return quat.rotate_inv(Controller(cfg).step(moving, ref).q_d, (0.0, 0.0, 1.0))[0]  # type: ignore[arg-type]

    no_drag = dataclasses.replace(SIH, position=dataclasses.replace(SIH.position, linear_drag=0.0))
    kd = 2 * 0.9 / 0.6  # (48)'s damping: p̈_x = -kd v, plus c/m v with the feed-forward
    assert thrust_axis_x(no_drag) == pytest.approx(-kd / np.hypot(kd, 9.81), rel=1e-9)
    assert thrust_axis_x(SIH) == pytest.approx((1.0 - kd) / np.hypot(1.0 - kd, 9.81), rel=1e-9)
