"""Telemetry that cannot be true is rejected like non-finite telemetry, and no timestamp becomes the clock."""

from __future__ import annotations

import math

import pytest

from tiltlink.link.mavlink.telemetry import Telemetry
from tiltlink.link.state import TelemetryLimits
from tiltlink.wire.mavlink import mavlink


def _att(ms: int, w: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> object:
    return mavlink.MAVLink_attitude_quaternion_message(ms, 1.0, 0.0, 0.0, 0.0, *w, (0.0,) * 4)


def _pos(ms: int, p: tuple[float, float, float] = (0.0, 0.0, -1.0), v: tuple[float, float, float] = (0.0,) * 3):
    return mavlink.MAVLink_local_position_ned_message(ms, *p, *v)


def _fresh(now: float = 10.0) -> Telemetry:
    tel = Telemetry(max_age=0.05)
    tel.update(_att(1000), now)
    tel.update(_pos(1000), now)
    assert tel.problem(now) is None
    return tel


@pytest.mark.parametrize(
    ("msg", "why"),
    [
        (_pos(1010, p=(1e31, 0.0, -1.0)), "position beyond"),
        (_pos(1010, p=(0.0, -2e4, 0.0)), "position beyond"),
        (_pos(1010, v=(0.0, 0.0, 150.0)), "velocity beyond"),
        (_att(1010, w=(0.0, 40.0, 0.0)), "body rates beyond"),
    ],
)
def test_implausible_values_are_rejected(msg: object, why: str) -> None:
    tel = _fresh()
    tel.update(msg, 10.01)
    assert why in (tel.problem(10.01) or "")


def test_the_limits_are_configurable() -> None:
    tel = Telemetry(limits=TelemetryLimits(position=50.0))
    tel.update(_att(1000), 0.0)
    tel.update(_pos(1000, p=(60.0, 0.0, 0.0)), 0.0)
    assert "position beyond 50 m" in (tel.problem(0.0) or "")


def test_a_far_future_timestamp_is_stale_data_not_a_clock() -> None:
    tel = _fresh()
    tel.update(_att(1000 + 3_600_000), 10.01)  # an hour ahead, 10 ms later
    assert "attitude timestamp jumped by +3.6e+03 s" in (tel.problem(10.01) or "")
    assert tel.t_att == 1.0, "the jumped time is not kept"
    tel.update(_att(1020), 10.02)  # the stream goes on: usable again
    tel.update(_pos(1020), 10.02)
    assert tel.problem(10.02) is None and tel.t_att == pytest.approx(1.02)


def test_a_timestamp_going_backwards_is_stale() -> None:
    tel = _fresh()
    tel.update(_pos(500), 10.01)
    assert "position timestamp jumped by -0.5 s" in (tel.problem(10.01) or "")


def test_a_slow_link_is_not_a_jump() -> None:
    """Message time may run ahead of the arrival time by the gap between samples plus JUMP_S."""
    tel = _fresh()
    tel.update(_att(1000 + 2500), 12.0)  # 2.5 s later on both clocks
    tel.update(_pos(1000 + 2500), 12.0)
    assert tel.problem(12.0) is None


def test_nan_still_wins_over_a_bound() -> None:
    tel = _fresh()
    tel.update(_pos(1010, p=(math.nan, 0.0, 0.0)), 10.01)
    assert "not finite" in (tel.problem(10.01) or "")


def test_a_reordered_sample_is_dropped_not_a_problem() -> None:
    """A datagram overtaken on the way (4 ms older than the newest) neither poisons the state nor flags it."""
    tel = _fresh()
    tel.update(_att(1010), 10.01)
    tel.update(_pos(1010, p=(1.0, 0.0, -1.0)), 10.01)
    tel.update(_att(1006, w=(0.0, 1.0, 0.0)), 10.011)
    tel.update(_pos(1006, p=(9.0, 0.0, -1.0)), 10.011)
    assert tel.problem(10.011) is None
    assert tel.t_att == pytest.approx(1.01) and tel.w == (0.0, 0.0, 0.0) and tel.p[0] == 1.0
    assert tel.out_of_order == 2 and tel.n_att == 2 and tel.n_pos == 2
