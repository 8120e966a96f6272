"""PX4's parameter value encoding in PARAM_VALUE / PARAM_SET's float field (``param_value``).

PX4 announces MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE: an integer parameter travels as its bytes
reinterpreted as a float (NAV_RCL_ACT = 2 reads 2.8e-45 when taken as a float), so it is decoded with ``struct``,
never with ``int(float)``. PX4 itself uses INT32 and REAL32 only; the smaller integer types are decoded from the
low bytes as the bytewise rule says. Used by tiltlink's parameter client and the SITL's parameter server.
"""

from __future__ import annotations

import struct

#: MAV_PARAM_TYPE values (MAVLink common.xml)
UINT8, INT8, UINT16, INT16, UINT32, INT32, REAL32 = 1, 2, 3, 4, 5, 6, 9

_F = struct.Struct("<f")
#: integer types and the struct format of their bytes at the start of the float field
INT_FORMATS: dict[int, struct.Struct] = {
    UINT8: struct.Struct("<B"),
    INT8: struct.Struct("<b"),
    UINT16: struct.Struct("<H"),
    INT16: struct.Struct("<h"),
    UINT32: struct.Struct("<I"),
    INT32: struct.Struct("<i"),
}


def f32(x: float) -> float:
    """``x`` rounded to the nearest float32, as the float field holds it."""
    return float(_F.unpack(_F.pack(x))[0])


def encode_value(value: float | int, param_type: int) -> float:
    """The float field carrying ``value`` of MAV_PARAM_TYPE ``param_type``: integers bytewise, REAL32 rounded to
    float32; ValueError for an integer type and a value that is not an integer."""
    fmt = INT_FORMATS.get(param_type)
    if fmt is None:
        return f32(float(value))
    if value != int(value):
        raise ValueError(f"an integer parameter cannot be set to {value!r}")
    return float(_F.unpack(fmt.pack(int(value)).ljust(4, b"\x00"))[0])


def decode_value(wire: float, param_type: int) -> float | int:
    """The parameter's value from the float field: an int for integer types (their bytes), else the float."""
    fmt = INT_FORMATS.get(param_type)
    if fmt is None:
        return float(wire)
    return int(fmt.unpack(_F.pack(wire)[: fmt.size])[0])


__all__ = [
    "INT8",
    "INT16",
    "INT32",
    "INT_FORMATS",
    "REAL32",
    "UINT8",
    "UINT16",
    "UINT32",
    "decode_value",
    "encode_value",
    "f32",
]  # fmt: skip
