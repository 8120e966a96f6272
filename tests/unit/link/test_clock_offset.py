"""Staleness by the autopilot's sample time (issue 14 item 5): the clock offset from TIMESYNC, robust to one
outlier; TelemetryState flags a delayed link that arrival times alone never show; MavlinkLink asks for TIMESYNC
with its keep-alive and takes the answer."""

from __future__ import annotations

import socket
import time

from tiltlink.control.geometry import Geometry
from tiltlink.link.clock import ClockOffset
from tiltlink.link.mavlink.vehicle import MavlinkLink
from tiltlink.link.state import TelemetryState
from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.vehicle_config import plus_layout


def _answer(c: ClockOffset, sent: float, peer: float, recv: float) -> bool:
    ns = int(sent * 1e9)
    c.request(ns)
    return c.answer(ns, int(peer * 1e9), recv)


def test_offset_is_the_midpoint_and_survives_one_outlier() -> None:
    c = ClockOffset()
    # the peer's clock is ours - 100 s; 2 ms round trips
    assert _answer(c, 200.000, 100.001, 200.002)
    assert c.offset is not None and abs(c.offset - 100.0) < 1e-9
    assert _answer(c, 201.000, 101.001, 201.002)
    assert _answer(c, 202.000, 101.500, 202.002)  # one answer far off (e.g. held up by a busy machine)
    assert abs(c.offset - 100.0) < 1e-9
    assert _answer(c, 203.000, 103.001, 203.002)
    assert abs(c.offset - 100.0) < 1e-9
    # a real step of the peer's clock (+0.5 s) is followed after two samples
    assert _answer(c, 204.000, 104.501, 204.002)
    assert _answer(c, 205.000, 105.501, 205.002)
    assert abs(c.offset - 99.5) < 1e-9


def test_answers_to_no_request_of_ours_are_ignored() -> None:
    c = ClockOffset()
    assert not c.answer(123, 10**9, 1.0)  # never asked
    assert _answer(c, 10.0, 5.0, 10.002)
    assert not c.answer(int(10.0 * 1e9), 6 * 10**9, 10.003)  # a duplicate of an answered one
    assert c.answers == 1 and c.ignored == 2
    assert c.offset is not None and abs(c.offset - 5.001) < 1e-9


def _fresh_state(delay: float) -> tuple[TelemetryState, float]:
    """Samples stamped on a peer clock 100 s behind ours, arriving ``delay`` s after they were taken."""
    tel = TelemetryState(max_age=0.05)
    now = 1000.0
    t_peer = now - 100.0 - delay
    tel.attitude((1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    tel.stamp_attitude(t_peer, now)
    tel.position((0.0, 0.0, -1.0), (0.0, 0.0, 0.0))
    tel.stamp_position(t_peer, now)
    return tel, now


def test_a_delayed_link_is_stale_by_sample_time_though_it_arrived_just_now() -> None:
    tel, now = _fresh_state(delay=0.1)
    assert tel.problem(now) is None  # no clock offset yet: arrival time only (as before)
    _answer(tel.clock, now - 0.2, now - 100.0 - 0.1, now)  # 200 ms round trip, symmetric
    prob = tel.problem(now)
    assert prob is not None and "stale by its sample time" in prob and "100 ms" in prob
    assert abs(tel.sample_age(now) - 0.1) < 1e-6


def test_a_prompt_link_is_fresh_by_sample_time() -> None:
    tel, now = _fresh_state(delay=0.01)
    _answer(tel.clock, now - 0.02, now - 100.0 - 0.01, now)
    assert tel.problem(now) is None
    assert tel.problem(now + 0.045) is not None  # and it ages on our clock


def test_lockstep_staleness_ignores_the_offset() -> None:
    tel, now = _fresh_state(delay=0.1)
    _answer(tel.clock, now - 0.2, now - 100.0 - 0.1, now)
    assert tel.problem(tel.t_att, lockstep=True) is None


def test_the_link_sends_timesync_with_its_keepalive_and_takes_the_answer() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    pos, spin = plus_layout(0.17)
    link = MavlinkLink("rates", Geometry("plus", pos, spin, 0.17, 0.2, 3.4, 0.016), f"udpin:127.0.0.1:{port}",
                       lockstep=False)  # fmt: skip
    px4 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    px4.bind(("127.0.0.1", 0))
    px4.settimeout(1.0)
    mav, parser = new_parser(1, 1), new_parser(0, 0)
    boot = time.monotonic() - 50.0  # the autopilot booted 50 s ago: its clock is ours - boot

    def send(msg: object) -> None:
        buf = msg.pack(mav)  # type: ignore[attr-defined]
        mav.seq = (mav.seq + 1) & 0xFF
        px4.sendto(bytes(buf), ("127.0.0.1", port))

    try:
        link.conn.open()
        send(mavlink.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3))
        end = time.monotonic() + 1.0
        while link.transport.locked is None and time.monotonic() < end:
            link.poll(0.01)
        t_request = time.monotonic()  # the offset's error is at most the round trip from here to its answer
        link.keepalive()
        request = None
        end = time.monotonic() + 1.0
        while request is None and time.monotonic() < end:
            data, _ = px4.recvfrom(65535)
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "TIMESYNC":
                    request = m
        assert request is not None and request.tc1 == 0
        send(mavlink.MAVLink_timesync_message(int((time.monotonic() - boot) * 1e9), request.ts1))
        end = time.monotonic() + 1.0
        while link.telemetry.clock.offset is None and time.monotonic() < end:
            link.poll(0.01)
        offset = link.telemetry.clock.offset
        round_trip = time.monotonic() - t_request  # a loaded machine's scheduling delays widen it, never the rule
        assert offset is not None and abs(offset - boot) <= round_trip + 1e-3
    finally:
        link.close()
        px4.close()
