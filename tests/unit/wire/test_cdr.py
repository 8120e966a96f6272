"""The one CDR codec (tiltlink.wire.cdr): .msg text parsing, XCDR1 alignment against layouts packed by hand,
both framings (Zenoh: encapsulation header + body; DDS-XRCE: the body alone), decoding from the front, and
refusals (short buffers, another encapsulation, values that do not fit)."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tiltlink.wire import uorb
from tiltlink.wire.cdr import CDR_LE_HEADER, CdrError, Field, Layout, parse_fields

MOTORS = uorb.layout("ActuatorMotors", "main")
ODOMETRY = uorb.layout("VehicleOdometry", "main")


def test_msg_text_parsing_skips_constants_and_comments_and_reads_compact_lists() -> None:
    fields = parse_fields("""
        uint32 MESSAGE_VERSION = 0
        uint64 timestamp # [us]
        uint8 ARMING_STATE_ARMED = 2
        float32[3] xyz; bool flag
    """)
    assert fields == (Field("uint64", "timestamp"), Field("float32", "xyz", 3), Field("bool", "flag"))
    assert Layout("X", fields).size == 8 + 12 + 1
    for bad in ("string name", "float32[] xs", "float32[0] xs", "uint64", "Vector3 v"):
        with pytest.raises(ValueError):
            parse_fields(bad)
    with pytest.raises(ValueError, match="duplicate"):
        Layout("X", "uint8 a; uint8 a")


@pytest.mark.parametrize(
    ("text", "hand"),
    [
        ("uint8 a; uint64 b", "<B7xQ"),
        ("bool a; uint16 b; uint8 c; uint32 d", "<?xHB3xI"),
        ("uint8 a; float64 b; uint8 c; int32 d; int8 e", "<B7xdB3xib"),
        ("uint64 t; uint16 r; float32[12] c", "<QH2x12f"),
        ("uint8 a; int16 b; uint8 c; float32[2] d; uint8 e", "<BxhB3x2fB"),
    ],
)
def test_each_primitive_aligns_to_its_own_size_and_nothing_pads_the_end(text: str, hand: str) -> None:
    layout = Layout("X", text)
    assert layout.size == struct.calcsize(hand)
    n = len(struct.unpack(hand, bytes(struct.calcsize(hand))))
    values = tuple(range(1, n + 1))
    assert layout.pack_body(*values) == struct.pack(hand, *values)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(width=32, allow_nan=False), min_size=12, max_size=12), st.integers(0, 2**64 - 1))
def test_actuator_motors_in_both_framings_match_a_hand_written_layout(control: list[float], ts: int) -> None:
    body = struct.pack("<QQH2x12f", ts, ts, 3, *control)
    assert MOTORS.pack_body(ts, ts, 3, *control) == body
    assert MOTORS.pack(ts, ts, 3, *control) == b"\x00\x01\x00\x00" + body
    assert MOTORS.unpack_body(body) == MOTORS.unpack(CDR_LE_HEADER + body) == (ts, ts, 3, *control)
    values = {"timestamp": ts, "timestamp_sample": ts, "reversible_flags": 3, "control": tuple(control)}
    assert MOTORS.decode_body(body) == MOTORS.decode(CDR_LE_HEADER + body) == values
    assert MOTORS.encode_body(values) == body and MOTORS.encode(values) == CDR_LE_HEADER + body


def test_decoding_reads_the_body_from_the_front_and_ignores_trailing_bytes() -> None:
    values = {**ODOMETRY.defaults(), "timestamp": 7, "q": (1.0, 0.0, 0.0, 0.0), "quality": -3, "pose_frame": 1}
    wire = ODOMETRY.encode(values, trailing=b"\xff" * 26)  # PX4: 140 B on the wire for a 114 B body
    assert len(wire) == 4 + 114 + 26
    assert ODOMETRY.decode(wire) == ODOMETRY.decode(wire[:118]) == values
    body = ODOMETRY.encode_body(values)
    assert ODOMETRY.decode_body(b"\xaa" * 4 + body + b"\xee" * 3, offset=4) == values  # inside a submessage


def test_short_buffers_another_encapsulation_and_misfit_values_are_errors() -> None:
    wire = ODOMETRY.encode({})
    for short in (b"", CDR_LE_HEADER, wire[:117]):
        with pytest.raises(CdrError, match="need at least 118"):
            ODOMETRY.decode(short)
    with pytest.raises(CdrError, match="needs 114"):
        ODOMETRY.decode_body(wire[4:-1])  # a DATA body one byte short: PX4 would read past its end
    with pytest.raises(CdrError, match="needs 114"):
        ODOMETRY.unpack_body(wire, offset=5)
    with pytest.raises(CdrError, match="little endian"):
        ODOMETRY.decode(b"\x00\x00\x00\x00" + wire[4:])  # big-endian CDR: not what PX4 sends
    for bad in ({"pose_frame": 256}, {"quality": -129}, {"position": (1.0, 2.0, 3.0, 4.0)},
                {"position": (1.0,)}, {"reset_counter": 1.5}, {"timestamp": math.inf}):  # fmt: skip
        with pytest.raises(CdrError):
            ODOMETRY.encode(bad)
    with pytest.raises(CdrError):
        MOTORS.pack_body(1, 2)


def test_nan_survives_and_float32_rounds_once() -> None:
    q = (math.nan, 0.1, -0.2, 0.3)
    back = ODOMETRY.decode_body(ODOMETRY.encode_body({"q": q}))["q"]
    assert math.isnan(back[0])
    assert back[1:] == struct.unpack("<3f", struct.pack("<3f", *q[1:]))


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=240))
def test_garbage_never_crashes_a_decoder(data: bytes) -> None:
    for name in uorb.MESSAGES:
        layout = uorb.layout(name, "main")
        for decode in (layout.decode, layout.decode_body):
            try:
                decode(data)
            except CdrError:
                pass
