"""OffboardStallWatch: PX4's offboard-loss failsafe while we still send is a stalled path; nothing else is."""

from __future__ import annotations

from tiltlink.link.offboard_stall import OffboardStallWatch


def _flying(w: OffboardStallWatch, t: float = 0.0) -> None:
    w.published(t)
    assert w.status(t, armed=True, offboard=True, failsafe=False) is None


def _send(w: OffboardStallWatch, t0: float, t1: float) -> None:
    """Set points every 10 ms from t0 to t1."""
    for k in range(round((t1 - t0) / 0.01) + 1):
        w.published(t0 + 0.01 * k)


def test_a_failsafe_while_we_send_is_a_stall_said_once() -> None:
    w = OffboardStallWatch(quiet=0.5)
    _flying(w)
    _send(w, 0.0, 1.0)
    said = w.status(1.01, armed=True, offboard=False, failsafe=True, mode="nav_state 4 AUTO_LOITER")
    assert said is not None and "stalled" in said and "AUTO_LOITER" in said and "10 ms" in said
    assert "\n" not in said
    _send(w, 1.0, 1.2)
    assert w.status(1.2, armed=True, offboard=False, failsafe=True) is None  # once
    _send(w, 1.2, 2.0)
    _flying(w, 2.0)  # OFFBOARD again: watching again
    assert w.status(2.0, armed=True, offboard=False, failsafe=True) is not None


def test_a_disarming_failsafe_while_we_send_is_a_stall() -> None:
    w = OffboardStallWatch()
    _flying(w)
    assert w.status(0.1, armed=False, offboard=True, failsafe=True) is not None


def test_a_mode_switch_without_failsafe_is_not_a_stall() -> None:
    w = OffboardStallWatch()
    _flying(w)
    _send(w, 0.0, 1.0)
    assert w.status(1.0, armed=True, offboard=False, failsafe=False) is None


def test_a_failsafe_after_we_stopped_sending_is_the_expected_one() -> None:
    w = OffboardStallWatch(quiet=0.5)
    _flying(w)
    assert w.status(1.5, armed=True, offboard=False, failsafe=True) is None


def test_nothing_before_flying_in_offboard() -> None:
    w = OffboardStallWatch()
    w.published(0.0)
    assert w.status(0.0, armed=False, offboard=False, failsafe=True) is None
    assert w.status(0.0, armed=True, offboard=False, failsafe=True) is None


def test_a_failsafe_left_over_from_a_pause_in_our_stream_is_no_stall() -> None:
    """After a link loss (--reconnect) the bridge streams again while PX4 is still in the failsafe of the loss."""
    w = OffboardStallWatch(quiet=0.5)
    _flying(w)
    _send(w, 3.0, 3.1)  # the stream starts over after 3 s without a set point
    assert w.status(3.1, armed=True, offboard=False, failsafe=True) is None
    _send(w, 3.1, 3.3)
    assert w.status(3.3, armed=True, offboard=True, failsafe=False) is None  # OFFBOARD again, during this stream
    _send(w, 3.3, 3.5)
    assert w.status(3.5, armed=True, offboard=False, failsafe=True) is not None
