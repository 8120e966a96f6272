"""The link's wire layer: the C-speed checksum and the frame splitter agree with pymavlink exactly, survive
garbage, corruption, chunking and MAVLink 1; the telemetry fast path equals the decoded path; URLs parse."""

from __future__ import annotations

import math
import os
import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tiltlink.link.mavlink.telemetry import Telemetry
from tiltlink.link.mavlink.transport import LinkError, parse_url
from tiltlink.wire.mavlink import mavlink, mcrf4xx, new_parser
from tiltlink.wire.mavlink_framing import FrameParser, RawMessage


def _slow_crc(data: bytes, crc: int = 0xFFFF) -> int:
    for b in data:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = (crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)
    return crc


@given(st.binary(max_size=300), st.integers(0, 0xFFFF))
def test_crc_equals_mavlink_x25(data: bytes, init: int) -> None:
    assert mcrf4xx(data, init) == _slow_crc(data, init)


def _messages(rng: random.Random, n: int) -> list:
    out = []
    for k in range(n):
        t = k * 1000
        q = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))
        kind = k % 5
        if kind == 0:
            m = mavlink.MAVLink_hil_state_quaternion_message(
                t, q, 0.1, -0.2, 0.3, 473977418 + k, 85455939 - k, 488000 + k, 1, -2, 3, 0, 0, 4, 5, -6
            )
        elif kind == 1:
            m = mavlink.MAVLink_attitude_quaternion_message(t, *q, 0.5, 0.6, -0.7, (0.0, 0.0, 0.0, 0.0))
        elif kind == 2:
            m = mavlink.MAVLink_local_position_ned_message(t, 1.5, -2.5, -3.5, 0.25, 0.5, -0.75)
        elif kind == 3:
            m = mavlink.MAVLink_heartbeat_message(2, 12, 157, 0x00060000, 4, 3)
        else:
            m = mavlink.MAVLink_statustext_message(4, b"Arming denied", 0, 0)
        out.append(m)
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_frame_parser_matches_pymavlink_through_garbage_and_chunking(seed: int) -> None:
    rng = random.Random(seed)
    enc = new_parser(1, 1)
    stream = bytearray()
    sent = []
    for m in _messages(rng, 25):
        if rng.random() < 0.2:
            stream += os.urandom(rng.randint(1, 12)).replace(b"\xfd", b"\x00").replace(b"\xfe", b"\x00")
        buf = m.pack(enc)
        enc.seq = (enc.seq + 1) & 0xFF
        if rng.random() < 0.1:  # corrupt one payload byte: the frame must be dropped
            bad = bytearray(buf)
            bad[12] ^= 0x55
            stream += bad
        else:
            stream += buf
            sent.append(m)
    ref = new_parser()
    fp = FrameParser()
    got = []
    i = 0
    while i < len(stream):  # random chunk sizes: frames split across reads
        j = min(len(stream), i + rng.randint(1, 90))
        got += [fp.decode(f, mid) for f, mid, _, _ in fp.feed(bytes(stream[i:j]))]
        i = j
    assert [m.get_type() for m in got] == [m.get_type() for m in sent]  # corrupt frames dropped, rest kept
    expected = [m for m in (ref.parse_buffer(bytes(stream)) or []) if m.get_type() != "BAD_DATA"]
    assert [m.to_dict() for m in got] == [m.to_dict() for m in expected]
    assert [bytes(m.get_msgbuf()) for m in got] == [bytes(m.get_msgbuf()) for m in expected]
    assert all(m.get_srcSystem() == 1 and m.get_srcComponent() == 1 for m in got)


def test_frame_parser_reads_mavlink1() -> None:
    enc = new_parser(3, 7)
    m = mavlink.MAVLink_attitude_quaternion_message(5, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, (0.0,) * 4)
    buf = m.pack(enc, force_mavlink1=True)
    assert buf[0] == 0xFE
    ((frame, mid, sysid, compid),) = FrameParser().feed(buf)
    assert (mid, sysid, compid) == (31, 3, 7)
    assert FrameParser().decode(frame, mid).rollspeed == pytest.approx(0.1)


def test_raw_telemetry_equals_decoded_telemetry() -> None:
    enc = new_parser(1, 200)
    fp = FrameParser()
    msgs = _messages(random.Random(3), 15)
    fast, slow = Telemetry(), Telemetry()
    for k, m in enumerate(msgs):
        if m.get_type() == "STATUSTEXT" or m.get_type() == "HEARTBEAT":
            continue
        buf = m.pack(enc)
        ((frame, mid, sysid, compid),) = fp.feed(buf)
        raw = RawMessage(fp, frame, mid, sysid, compid)
        assert raw.get_type() == m.get_type()
        assert raw.values == fp.unpack(frame, mid)  # RawMessage unpacks in place, as FrameParser.unpack does
        t_fast = fast.update(raw, float(k))
        t_slow = slow.update(raw.decoded(), float(k))
        assert t_fast == t_slow
        for a in ("q", "w", "p", "v", "t_att", "t_pos"):
            x, y = getattr(fast, a), getattr(slow, a)
            assert x == pytest.approx(y, nan_ok=True), a
    assert fast.have_attitude and fast.have_position


def test_telemetry_frames_and_checks() -> None:
    tel = Telemetry(max_age=0.05)
    # PX4: yaw 90 deg (east), climbing 1 m/s, 2 m up
    h = math.sqrt(0.5)
    tel.update(mavlink.MAVLink_attitude_quaternion_message(1000, h, 0, 0, h, 0.1, 0.2, 0.3, (0.0,) * 4), 0.0)
    tel.update(mavlink.MAVLink_local_position_ned_message(1000, 1.0, 2.0, -2.0, 0.0, 0.0, -1.0), 0.0)
    assert tel.q == pytest.approx((h, 0.0, 0.0, -h))
    assert tel.w == pytest.approx((0.1, -0.2, -0.3))
    assert tel.p == pytest.approx((1.0, -2.0, 2.0)) and tel.v[2] == pytest.approx(1.0)
    assert tel.problem(0.01) is None
    assert "stale" in (tel.problem(0.2) or "")
    assert tel.problem(1.03, lockstep=True) is None  # lockstep: only the lag between the groups counts
    tel.update(mavlink.MAVLink_attitude_quaternion_message(1100, 0.5, 0, 0, 0, 0, 0, 0, (0.0,) * 4), 0.1)
    assert "not unit" in (tel.problem(0.1) or "")
    tel.update(mavlink.MAVLink_attitude_quaternion_message(1200, math.nan, 0, 0, 0, 0, 0, 0, (0.0,) * 4), 0.1)
    assert "not finite" in (tel.problem(0.1) or "")


def test_urls() -> None:
    assert parse_url("udpin:127.0.0.1:14540").url == "udpin:127.0.0.1:14540"
    assert parse_url("udp:0.0.0.0:14550").kind == "udpin"
    assert parse_url("tcp:localhost:4560").port == 4560
    assert parse_url("serial:/dev/ttyACM0").url == "serial:/dev/ttyACM0:921600"
    for bad in ("/dev/ttyACM0", "udpin:127.0.0.1", "tcp:host:port", "udpin:1.2.3.4:70000", "serial:/dev/x:12345"):
        with pytest.raises(LinkError):
            parse_url(bad)


def test_odometry_is_a_fallback_position_source() -> None:
    tel = Telemetry()
    odo = mavlink.MAVLink_odometry_message(
        1000, 1, 12, 1.0, 2.0, -3.0, (1.0, 0.0, 0.0, 0.0), 0.5, 0.0, 0.0, 0, 0, 0, [math.nan] * 21, [math.nan] * 21
    )
    tel.update(odo, 0.0)
    assert tel.p == pytest.approx((1.0, -2.0, 3.0)) and tel.v == pytest.approx((0.5, 0.0, 0.0))
    tel.update(mavlink.MAVLink_local_position_ned_message(1001, 5.0, 0.0, 0.0, 0.0, 0.0, 0.0), 0.0)
    tel.update(odo, 0.0)  # once LOCAL_POSITION_NED flows, ODOMETRY no longer moves the estimate
    assert tel.p == pytest.approx((5.0, 0.0, 0.0))


def _free(kind: int) -> int:
    import socket

    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _exchange(a, b) -> None:  # type: ignore[no-untyped-def]
    """b speaks first, a answers: both see the other's heartbeat (system 255 on both ends, as a bridge)."""
    import time

    b.send_heartbeat()
    got_a = []
    deadline = time.monotonic() + 2.0
    while not got_a and time.monotonic() < deadline:
        got_a = [m for m in a.poll(0.05) if m.get_type() == "HEARTBEAT"]
    a.send_heartbeat()
    got_b = []
    while not got_b and time.monotonic() < deadline:
        got_b = [m for m in b.poll(0.05) if m.get_type() == "HEARTBEAT"]
    assert got_a and got_b


def test_udpin_udpout_and_tcpin_tcp_links_talk() -> None:
    import socket
    import threading

    from tiltlink.link.mavlink.transport import Link

    port = _free(socket.SOCK_DGRAM)
    a, b = Link(f"udpin:127.0.0.1:{port}", 255), Link(f"udpout:127.0.0.1:{port}", 255)
    a.open()
    b.open()
    try:
        _exchange(a, b)
    finally:
        a.close()
        b.close()
    port = _free(socket.SOCK_STREAM)
    server = Link(f"tcpin:127.0.0.1:{port}", 255)
    t = threading.Thread(target=server.open, kwargs={"timeout": 3.0})
    t.start()
    client = Link(f"tcp:127.0.0.1:{port}", 255)
    client.open(timeout=3.0)
    t.join(3.0)
    try:
        _exchange(server, client)
    finally:
        server.close()
        client.close()


def test_tcp_connect_refused_is_a_clear_link_error() -> None:
    import socket

    from tiltlink.link.mavlink.transport import Link

    port = _free(socket.SOCK_STREAM)
    with pytest.raises(LinkError, match=f"cannot connect to tcp:127.0.0.1:{port}"):
        Link(f"tcp:127.0.0.1:{port}").open(timeout=0.3)
