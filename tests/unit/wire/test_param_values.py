"""PX4's parameter value encoding (tiltlink.wire.params), against bytes fixed by hand: an integer parameter's
bytes sit in the float field (PX4's PARAM_ENCODE_BYTEWISE), a REAL32 is itself; the type numbers are MAVLink's."""

from __future__ import annotations

import math
import struct

import pytest

from tiltlink.wire import params
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.params import INT32, REAL32, decode_value, encode_value


def _field_bytes(x: float) -> bytes:
    return struct.pack("<f", x)


@pytest.mark.parametrize(
    ("value", "ptype", "field"),
    [
        (2, INT32, "02000000"),  # NAV_RCL_ACT = 2: the float 2.8e-45
        (-7, INT32, "f9ffffff"),
        (2**31 - 1, INT32, "ffffff7f"),  # a NaN as a float: must survive the round trip bytewise
        (200, params.UINT8, "c8000000"),
        (-2, params.INT16, "feff0000"),
        (0.5, REAL32, "0000003f"),
        (-1.0, REAL32, "000080bf"),
    ],
)
def test_values_sit_in_the_float_field_as_px4_puts_them(value: float, ptype: int, field: str) -> None:
    wire = encode_value(value, ptype)
    assert _field_bytes(wire) == bytes.fromhex(field)
    back = decode_value(wire, ptype)
    assert back == value and type(back) is (float if ptype == REAL32 else int)


def test_int32_from_a_received_float_is_decoded_from_its_bytes() -> None:
    wire = struct.unpack("<f", bytes.fromhex("02000000"))[0]
    assert wire == pytest.approx(2.8e-45, rel=0.01) and decode_value(wire, INT32) == 2
    assert math.isnan(encode_value(2**31 - 1, INT32))


def test_real32_is_rounded_to_what_the_field_holds() -> None:
    assert encode_value(0.1, REAL32) == struct.unpack("<f", struct.pack("<f", 0.1))[0] != 0.1


def test_an_integer_parameter_refuses_a_fraction() -> None:
    with pytest.raises(ValueError, match="integer"):
        encode_value(1.5, INT32)


def test_type_numbers_are_mavlinks() -> None:
    for name in ("UINT8", "INT8", "UINT16", "INT16", "UINT32", "INT32", "REAL32"):
        assert getattr(params, name) == getattr(mavlink, f"MAV_PARAM_TYPE_{name}")
