"""``level_hold``: the rates-mode hold of the safety gate, a level attitude at the last heading near hover."""

from __future__ import annotations

import math

import pytest

from tiltlink.px4.setpoints import HOLD_THRUST_BAND, level_hold
from tiltlink.wire.frames import rotate_frd_to_ned


def _q_flu_nwu(yaw: float, roll: float) -> tuple[float, float, float, float]:
    """Yaw about z up (NWU), then roll about body x (FLU): q = q_yaw q_roll (Hamilton)."""
    cy, sy, cr, sr = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(roll / 2), math.sin(roll / 2)
    return (cy * cr, cy * sr, sy * sr, sy * cr)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0, 3.1])
def test_the_hold_is_level_with_the_last_heading_in_px4_frames(yaw: float) -> None:
    hold = level_hold(_q_flu_nwu(yaw, 0.4), 0.5, 0.5)
    assert hold[:4] == (0.0, 0.0, 0.0, 0.5)
    q_ned = hold[4:]
    assert math.isclose(sum(c * c for c in q_ned), 1.0)
    down = rotate_frd_to_ned(q_ned, (0.0, 0.0, 1.0))  # body down is earth down: level
    assert down == pytest.approx((0.0, 0.0, 1.0), abs=1e-12)
    fwd = rotate_frd_to_ned(q_ned, (1.0, 0.0, 0.0))  # heading NED: yaw NWU negated (y west vs east)
    assert fwd == pytest.approx((math.cos(yaw), -math.sin(yaw), 0.0), abs=1e-12)


def test_the_thrust_is_the_last_one_clamped_to_a_band_around_hover() -> None:
    q = (1.0, 0.0, 0.0, 0.0)
    assert level_hold(q, 0.52, 0.5)[3] == 0.52
    assert level_hold(q, 0.9, 0.5)[3] == pytest.approx(0.5 * (1 + HOLD_THRUST_BAND))
    assert level_hold(q, 0.0, 0.5)[3] == pytest.approx(0.5 * (1 - HOLD_THRUST_BAND))
    assert level_hold(q, math.nan, 0.5)[3] == 0.5


def test_a_bad_attitude_holds_heading_north() -> None:
    assert level_hold((math.nan, 0.0, 0.0, 0.0), 0.5, 0.5)[4:] == (1.0, 0.0, 0.0, 0.0)
    assert level_hold((0.0, 0.0, 0.0, 0.0), 0.5, 0.5)[4:] == (1.0, 0.0, 0.0, 0.0)
