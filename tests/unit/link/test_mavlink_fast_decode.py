"""The MAVLink receive path's shortcuts equal pymavlink: the log records built from the unpacked payload
(``RecordBuilder``) for every message of the dialect, the telemetry read from the payload tuple (ODOMETRY,
TIMESYNC and the other raw ids) against the decoded messages, and the transport's ``decode_ids`` (frames
nobody reads are skipped but counted and recorded; signing still gates them). Bytes come from pymavlink's
encoder; the reference decode is pymavlink's own ``parse_buffer``."""

from __future__ import annotations

import math
import random
import struct
from typing import Any

import pytest

from tiltlink.link.mavlink.records import RecordBuilder, wire_record
from tiltlink.link.mavlink.telemetry import RAW_IDS, Telemetry
from tiltlink.link.mavlink.transport import Link
from tiltlink.link.wire_tap import WireTap
from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.mavlink_framing import FrameParser, RawMessage
from tiltlink.wire.signing import Signing

_INT_RANGES = {
    "int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
    "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1), "uint8_t_mavlink_version": (0, 255),
}  # fmt: skip


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _value(rng: random.Random, ftype: str, length: int) -> Any:
    if ftype == "char":
        return "".join(rng.choice("ABCxyz_09") for _ in range(rng.randint(0, length))).encode()
    one: Any
    if ftype in ("float", "double"):
        one = lambda: _f32(rng.uniform(-1e3, 1e3)) if ftype == "float" else rng.uniform(-1e6, 1e6)  # noqa: E731
    else:
        lo, hi = _INT_RANGES[ftype]
        one = lambda: rng.randint(lo, hi)  # noqa: E731
    return [one() for _ in range(length)] if length else one()


def _random_message(cls: Any, rng: random.Random) -> Any:
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    args = [_value(rng, t, lengths[n]) for n, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)]
    return cls(*args)


def _record_fields_equal(a: dict[str, Any], b: dict[str, Any]) -> bool:
    return list(a) == list(b) and all(
        x == y or (x != x and y != y) for x, y in zip(a.values(), b.values(), strict=True)
    )


@pytest.mark.parametrize("seed", [1, 2])
def test_records_from_the_payload_equal_pymavlinks_decode_for_every_message(seed: int) -> None:
    rng = random.Random(seed)
    enc, ref, fp, builder = new_parser(3, 7), new_parser(), FrameParser(), RecordBuilder()
    checked = 0
    for _msg_id, cls in sorted(mavlink.mavlink_map.items()):
        buf = bytes(_random_message(cls, rng).pack(enc))
        enc.seq = (enc.seq + 1) & 0xFF
        (decoded,) = ref.parse_buffer(buf)  # pymavlink's own parser
        ((frame, mid, sysid, compid),) = fp.feed(buf)
        fast = builder.record(RawMessage(fp, frame, mid, sysid, compid))
        slow = wire_record(decoded)
        assert fast._replace(fields={}) == slow._replace(fields={}), cls.msgname
        assert _record_fields_equal(fast.fields, slow.fields), (cls.msgname, fast.fields, slow.fields)
        checked += 1
    assert checked == len(mavlink.mavlink_map) > 200


def test_records_of_truncated_mavlink2_payloads_and_of_sent_frames() -> None:
    # trailing zeros are cut on the wire (MAVLink 2): the layout must still see every field, zeros included
    enc, fp, builder = new_parser(1, 1), FrameParser(), RecordBuilder()
    m = mavlink.MAVLink_attitude_quaternion_message(5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, [0.0] * 4)
    buf = bytes(m.pack(enc))
    assert buf[1] < 48  # truncated
    ((frame, mid, sysid, compid),) = fp.feed(buf)
    rec = builder.record(RawMessage(fp, frame, mid, sysid, compid))
    assert rec.fields == {"time_boot_ms": 5, "q1": 1.0, "q2": 0.0, "q3": 0.0, "q4": 0.0, "rollspeed": 0.0,
                          "pitchspeed": 0.0, "yawspeed": 0.0, "repr_offset_q": [0.0] * 4}  # fmt: skip
    assert rec == wire_record(new_parser().parse_buffer(buf)[0])


def _telemetry_messages() -> list[Any]:
    h = math.sqrt(0.5)
    nan21 = [math.nan] * 21
    m = mavlink
    return [
        m.MAVLink_odometry_message(
            2000, 1, 12, 1.0, 2.0, -3.0, [h, 0.0, 0.0, h], 0.5, 0.25, -0.125, 0.1, 0.2, 0.3, nan21, nan21, 0, 2, 100
        ),
        m.MAVLink_odometry_message(
            4000, 1, 1, 1.5, 2.5, -3.5, [1.0, 0.0, 0.0, 0.0], 0.5, 0.0, 0.0, 0, 0, 0, nan21, nan21, 0, 2, 100
        ),
        m.MAVLink_attitude_quaternion_message(6, h, 0.0, 0.0, h, 0.1, -0.2, 0.3, [0.0] * 4),
        m.MAVLink_timesync_message(0, 123456789),  # the autopilot's own request: no answer to us
        m.MAVLink_timesync_message(5_000_000_000, 10_000_000),  # an answer: tc1 = its clock, ts1 = ours
        m.MAVLink_local_position_ned_message(8, 1.0, -2.0, -3.0, 0.5, 0.5, -0.5),
        m.MAVLink_odometry_message(
            10000, 1, 1, 9.0, 9.0, 9.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0, 0, 0, nan21, nan21, 0, 2, 100
        ),  # fmt: skip  (after LOCAL_POSITION_NED: ignored)
        m.MAVLink_hil_sensor_message(20000, *([0.0] * 13), 0x1FFF),
        m.MAVLink_hil_state_quaternion_message(
            30000, [h, 0.0, h, 0.0], 0.1, 0.2, 0.3, 473977418, 85455939, 488000, 1, -2, 3, 0, 0, 4, 5, -6
        ),
    ]


def test_raw_telemetry_equals_the_decoded_path_for_every_raw_id() -> None:
    enc, ref, fp = new_parser(1, 1), new_parser(), FrameParser()
    fast, slow = Telemetry(), Telemetry()
    seen = set()
    for k, m in enumerate(_telemetry_messages()):
        buf = bytes(m.pack(enc))
        ((frame, mid, _sys, _comp),) = fp.feed(buf)
        assert mid in RAW_IDS
        seen.add(mid)
        now = 0.01 * k
        if mid == mavlink.MAVLINK_MSG_ID_TIMESYNC:
            for tel in (fast, slow):
                tel.clock.request(10_000_000)
        t_fast = fast.update_raw(mid, fp.unpack(frame, mid), now)
        t_slow = slow.update_message(ref.parse_buffer(buf)[0], now)
        assert t_fast == t_slow, m.get_type()
        for a in ("q", "w", "p", "v", "t_att", "t_pos", "n_att", "n_pos"):  # t_clock: the raw path's only
            assert getattr(fast, a) == pytest.approx(getattr(slow, a), nan_ok=True), (m.get_type(), a)
        assert (fast.clock.answers, fast.clock.offset) == (slow.clock.answers, slow.clock.offset)
    assert seen == RAW_IDS
    assert fast.clock.answers == 1 and fast.t_clock == pytest.approx(0.03)


def test_odometry_in_body_frd_is_rotated_on_the_raw_path() -> None:
    (odo,) = _telemetry_messages()[:1]  # yaw 90 deg, child frame BODY_FRD: body vx 0.5 is north-east's east
    enc, fp = new_parser(1, 1), FrameParser()
    ((frame, mid, _s, _c),) = fp.feed(bytes(odo.pack(enc)))
    tel = Telemetry()
    tel.update_raw(mid, fp.unpack(frame, mid), 0.0)
    assert tel.v == pytest.approx((-0.25, -0.5, 0.125))  # NWU of NED (-0.25, 0.5, -0.125)
    assert tel.p == pytest.approx((1.0, -2.0, 3.0)) and tel.t_pos == pytest.approx(0.002)


def _fed_link(**kwargs: Any) -> Link:
    link = Link("udpin:127.0.0.1:0", 1, 0, **kwargs)
    link.tap = WireTap(RecordBuilder().record)
    return link


def test_decode_ids_skip_the_rest_but_count_and_record_it() -> None:
    enc = new_parser(1, 1)
    msgs = [
        mavlink.MAVLink_heartbeat_message(2, 12, 29, 0x03040000, 3, 3),
        mavlink.MAVLink_vfr_hud_message(1.0, 2.0, 90, 50, 489.0, 0.5),
        mavlink.MAVLink_command_ack_message(511, 0),
        mavlink.MAVLink_attitude_quaternion_message(6, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, [0.0] * 4),
        mavlink.MAVLink_attitude_message(7, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0),
    ]
    data = b"".join(bytes(m.pack(enc)) for m in msgs)
    link = _fed_link(raw_ids=RAW_IDS, decode_ids=frozenset({mavlink.MAVLINK_MSG_ID_COMMAND_ACK}))
    out: list[Any] = []
    link._parse(data, out)  # the datagram path without a socket
    assert [m.get_type() for m in out] == ["HEARTBEAT", "COMMAND_ACK", "ATTITUDE_QUATERNION"]
    assert type(out[2]) is RawMessage and type(out[0]) is not RawMessage  # HEARTBEAT is always decoded
    assert link.meter.counts == dict.fromkeys(("HEARTBEAT", "VFR_HUD", "COMMAND_ACK", "ATTITUDE_QUATERNION",
                                               "ATTITUDE"), 1)  # fmt: skip
    records = [e.record for e in link.tap.drain()]  # type: ignore[union-attr]
    assert [r.name for r in records] == [m.get_type() for m in msgs]  # every frame, in order
    assert records[1].fields["heading"] == 90 and records[4].fields["yaw"] == pytest.approx(0.3)
    everything = Link("udpin:127.0.0.1:0", 1, 0)  # without decode_ids (tools): every frame is decoded
    out = []
    everything._parse(data, out)
    assert [m.get_type() for m in out] == [m.get_type() for m in msgs]


def test_skipped_frames_still_pass_the_signing_gate() -> None:
    key = bytes(range(32))
    enc = new_parser(1, 1)
    unsigned = bytes(mavlink.MAVLink_vfr_hud_message(1.0, 2.0, 90, 50, 489.0, 0.5).pack(enc))
    link = _fed_link(raw_ids=RAW_IDS, decode_ids=frozenset(), signing=Signing(key, 0))
    out: list[Any] = []
    link._parse(unsigned, out)
    assert out == [] and link.meter.counts == {} and link.tap.drain() == []  # type: ignore[union-attr]
    assert link.signing is not None and link.signing.rejected_total() == 1
