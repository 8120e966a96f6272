"""The real-time drain: samples that arrived while the bridge slept are all taken, in arrival order, each with the
time it arrived (the kernel's receive stamp over UDP, the queueing time over Zenoh), never the time it was read.

Each datagram here is sent ``GAP`` apart and the drain runs ``GAP`` after the last one, so a link that stamped a
sample when it read it would be ``GAP`` or more off; the bounds checked are the send calls' own (the kernel
stamps a loopback datagram inside ``sendto``), with a margin far below ``GAP``.
"""

from __future__ import annotations

import socket
import time
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tests.harness.rx_stamps import once_stamping_is_on
from tiltlink.control.config import load_config
from tiltlink.link import arrival
from tiltlink.link.arrival import RxStamps, poll_until, sleep_and_drain
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.link.mavlink.telemetry import RAW_IDS, Telemetry
from tiltlink.link.mavlink.transport import Link
from tiltlink.link.zenoh.vehicle import ZenohLink
from tiltlink.wire.cdr import CDR_LE_HEADER
from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.uorb import values
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, encode_attachment

GAP = 0.03  # [s] between two datagrams, and from the last one to the drain
MARGIN = 0.005  # [s] for the clock conversion and the reading of the bounds


def _attitude(k: int) -> Any:
    return mavlink.MAVLink_attitude_quaternion_message(1000 + 30 * k, 1.0, 0.0, 0.0, 0.0, 0.01 * k, 0.0, 0.0, (0,) * 4)


def test_a_mavlink_udp_drain_takes_every_datagram_in_order_with_its_kernel_arrival_time() -> None:
    conn = Connection(Link("udpin:127.0.0.1:0", raw_ids=RAW_IDS), Telemetry(max_age=0.05))
    conn.open()
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = new_parser(1, 1)
    try:
        assert conn.transport.rx_stamped
        assert conn.transport.sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) >= 2 * 212992  # type: ignore[union-attr]
        addr = conn.transport.sock.getsockname()  # type: ignore[union-attr]
        once_stamping_is_on(lambda: tx.sendto(_attitude(-1).pack(enc), addr), lambda: conn.transport.drain([]))
        sent: list[tuple[float, float]] = []
        for k in range(5):
            buf = _attitude(k).pack(enc)
            before = time.monotonic()
            tx.sendto(buf, addr)
            sent.append((before, time.monotonic()))
            time.sleep(GAP)
        arrivals: list[float] = []
        msgs = conn.transport.drain(arrivals)
        assert [m.values[0] for m in msgs] == [1000 + 30 * k for k in range(5)]  # all, in arrival order
        for (before, after), t in zip(sent, arrivals, strict=True):
            assert before - MARGIN <= t <= after + MARGIN
        # through the connection: the telemetry takes each sample with its arrival, the newest one last
        for k in range(5, 8):
            before = time.monotonic()
            tx.sendto(_attitude(k).pack(enc), addr)
            after = time.monotonic()
            time.sleep(GAP)
        tel = conn.telemetry
        assert tel is not None
        n_att = tel.n_att
        assert len(conn.drain()) == 3
        assert tel.n_att == n_att + 3 and tel.w[0] == pytest.approx(0.07)
        assert before - MARGIN <= tel.arr_att <= after + MARGIN  # not the drain's time, GAP later
        assert conn.transport.drain([]) == []
    finally:
        tx.close()
        conn.close()


def test_rx_stamps_move_the_wall_clock_stamp_onto_the_monotonic_clock_never_past_the_drain() -> None:
    stamps = RxStamps()
    wall = stamps.now - stamps.offset - 0.25  # a quarter second before the drain, on the wall clock
    sec = int(wall)
    anc = [(socket.SOL_SOCKET, arrival.SO_TIMESTAMPNS, arrival._TIMESPEC.pack(sec, round((wall - sec) * 1e9)))]
    assert stamps.arrival(anc) == pytest.approx(stamps.now - 0.25, abs=1e-6)
    future = [(socket.SOL_SOCKET, arrival.SO_TIMESTAMPNS, arrival._TIMESPEC.pack(sec + 10, 0))]
    assert stamps.arrival(future) == stamps.now  # a wall-clock step: at most the drain's start
    assert stamps.arrival([]) == stamps.now  # no stamp: read now


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.sleeps.append(dt)
        self.now += dt


def test_sleep_and_drain_sleeps_to_the_end_in_bounded_slices_and_wakes_for_the_links_due_work(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    clock = _Clock()
    monkeypatch.setattr(time, "monotonic", clock.monotonic)
    monkeypatch.setattr(time, "sleep", clock.sleep)
    drains: list[float] = []

    def drain() -> int:
        drains.append(clock.now)
        return 2

    assert sleep_and_drain(drain, 100.004) == 2  # one sleep, one drain at the deadline
    assert drains == [pytest.approx(100.004)]
    drains.clear()
    assert sleep_and_drain(drain, clock.now + 0.05) == 6  # a long period: a drain at least every MAX_SLEEP_S
    assert max(clock.sleeps) <= arrival.MAX_SLEEP_S and drains[-1] == pytest.approx(100.054)
    drains.clear()
    held = [clock.now + 0.001]
    assert sleep_and_drain(drain, clock.now + 0.004, lambda: held.pop() if held else None) == 4
    assert drains == [pytest.approx(100.055), pytest.approx(100.058)]  # woken for the held work, then the end
    drains.clear()
    before = len(clock.sleeps)
    assert sleep_and_drain(drain, clock.now - 0.001) == 2  # the end passed (a late cycle): one drain, no sleep
    assert drains == [pytest.approx(100.058)] and len(clock.sleeps) == before


def test_poll_until_takes_each_arrival_as_it_comes(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = _Clock()
    monkeypatch.setattr(time, "monotonic", clock.monotonic)
    waits: list[float] = []

    def poll(timeout: float) -> int:  # data after 1 ms each time
        waits.append(timeout)
        clock.now += min(timeout, 0.001)
        return 1

    assert poll_until(poll, 100.0035) == 4
    assert waits[0] == pytest.approx(0.0035) and waits[-1] == pytest.approx(0.0005)


class _Pub:
    def __init__(self, sink: list[float]) -> None:
        self.sink = sink

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        self.sink.append(time.monotonic())


def _zenoh_link() -> tuple[ZenohLink, list[float]]:
    geometry = load_config(ROOT / "configs" / "sih_quadx.toml").geometry
    link = ZenohLink("motors", geometry, "zenoh:tcp/127.0.0.1:1", control_rate=100.0)
    puts: list[float] = []
    link._pubs.update({t: _Pub(puts) for t in ("/fmu/in/offboard_control_mode", *link.setpoints.topics)})
    return link, puts


def test_zenoh_samples_keep_the_time_they_were_queued_and_are_taken_in_order() -> None:
    link, _ = _zenoh_link()
    status = ZENOH_TOPICS["/fmu/out/vehicle_status"]
    fields: dict[str, Any] = status.layout.decode(CDR_LE_HEADER + bytes(status.layout.size))
    fields.update(system_id=1, arming_state=values.ARMING_STATE_ARMED, nav_state=values.NAV_STATE_OFFBOARD)
    att = encode_attachment(1, 0, bytes(16))
    link.feed(status.name, status.layout.encode(fields), att)
    link.poll(0.0)
    topic = ZENOH_TOPICS["/fmu/out/vehicle_attitude"]
    base = time.monotonic() - 1.0
    for k in range(4):
        f: dict[str, Any] = topic.layout.decode(CDR_LE_HEADER + bytes(topic.layout.size))
        f.update(timestamp=10_000 + 1000 * k, timestamp_sample=10_000 + 1000 * k, q=(1.0, 0.0, 0.0, 0.0))
        link.inbox.feed(topic.name, topic.layout.encode(f), att, arrival=base + 0.001 * k)
    n_att = link.telemetry.n_att
    assert link.take_until(time.monotonic() + 0.002) == 4
    assert link.telemetry.n_att == n_att + 4  # none went back in time: taken in order
    assert link.telemetry.arr_att == base + 0.003  # the newest's arrival, not the take's


def test_a_held_zenoh_set_point_wakes_the_sleep_when_due(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = _Clock()
    monkeypatch.setattr(time, "monotonic", clock.monotonic)
    monkeypatch.setattr(time, "sleep", clock.sleep)
    link, puts = _zenoh_link()  # spacing 7.5 ms
    link.send_setpoint((0.1,) * 4, 0, True)
    link.send_setpoint((0.2,) * 4, 0, True)  # held
    first = len(puts)  # the first set point's samples
    link.take_until(100.05)
    assert puts[first] == pytest.approx(100.0075)  # sent when due, not at the next drain or the end of the sleep
    assert clock.now == pytest.approx(100.05)
