"""Bringing a position/velocity sample forward by the thrust's acceleration (tiltlink.control.prediction)."""

from __future__ import annotations

import math

import pytest

from tiltlink.control.prediction import predict_translation, thrust_acceleration


def test_hover_thrust_level_is_no_acceleration():
    assert thrust_acceleration((1.0, 0.0, 0.0, 0.0), 0.68 * 9.81, 0.68, 9.81) == pytest.approx((0.0, 0.0, 0.0))


def test_a_pitch_forward_in_flu_accelerates_north_by_tan_of_the_tilt_at_hover_height():
    tilt = math.radians(30.0)  # body y (left) rotation by +30 deg tips the thrust axis towards +x (north)
    q = (math.cos(tilt / 2.0), 0.0, math.sin(tilt / 2.0), 0.0)
    f = 1.0 * 9.81 / math.cos(tilt)  # holds height
    a = thrust_acceleration(q, f, 1.0, 9.81)
    assert a == pytest.approx((9.81 * math.tan(tilt), 0.0, 0.0), abs=1e-12)


def test_no_thrust_is_free_fall():
    assert thrust_acceleration((1.0, 0.0, 0.0, 0.0), 0.0, 1.0, 9.81) == (0.0, 0.0, -9.81)


def test_constant_acceleration_is_integrated_exactly():
    p, v = predict_translation((1.0, 2.0, 3.0), (0.5, -1.0, 0.0), (2.0, 0.0, -4.0), 0.01)
    assert p == pytest.approx((1.0 + 0.005 + 1e-4, 2.0 - 0.01, 3.0 - 2e-4), abs=1e-15)
    assert v == pytest.approx((0.52, -1.0, -0.04), abs=1e-15)


def test_no_lag_is_the_sample():
    assert predict_translation((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0), 0.0) == (
        (1.0, 2.0, 3.0),
        (4.0, 5.0, 6.0),
    )
