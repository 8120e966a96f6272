"""The two Zenoh CDR codecs held to each other: the SITL's (sitl.zenoh, playing PX4) and tiltlink's
(tiltlink.link.zenoh, the client), written independently from the same notes and PX4's .msg files. For every
message both know, random field values are encoded with one and decoded with the other, both ways, and must come
back exactly (floats drawn as float32 values); the two encodings of the same values must be the same bytes.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sitl.zenoh.messages as ours
import tiltlink.link.zenoh.messages as theirs
from sitl.zenoh.cdr import Layout

PAIRS = sorted(
    name
    for name in theirs.__all__
    if isinstance(getattr(ours, name, None), Layout) and hasattr(getattr(theirs, name), "codec")
)

_INTS = {
    "uint8": (0, 2**8 - 1), "byte": (0, 255), "char": (0, 255), "int8": (-(2**7), 2**7 - 1),
    "uint16": (0, 2**16 - 1), "int16": (-(2**15), 2**15 - 1), "uint32": (0, 2**32 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint64": (0, 2**64 - 1), "int64": (-(2**63), 2**63 - 1),
}  # fmt: skip


def _scalar(typ: str) -> st.SearchStrategy[Any]:
    if typ == "bool":
        return st.booleans()
    if typ == "float32":
        return st.floats(width=32, allow_nan=False)
    if typ == "float64":
        return st.floats(allow_nan=False)
    lo, hi = _INTS[typ]
    return st.integers(lo, hi)


def _values(layout: Layout) -> st.SearchStrategy[dict[str, Any]]:
    parts = {}
    for f in layout.fields:
        s = _scalar(f.type)
        parts[f.name] = st.tuples(*[s] * f.count) if f.count else s
    return st.fixed_dictionaries(parts)


def _plain(d: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list | tuple) else v for k, v in d.items()}


def _common(name: str) -> Layout:
    """The SITL's layout cut to the fields tiltlink knows: those must be a prefix of the SITL's (a client may
    read only the front of a message, as tiltlink does for vehicle_land_detected)."""
    layout: Layout = getattr(ours, name)
    names = [f[0] for f in getattr(theirs, name).fields]
    assert names == [f.name for f in layout.fields[: len(names)]], name
    return layout if len(names) == len(layout.fields) else Layout(layout.name, layout.fields[: len(names)])


def test_the_twins_know_the_same_messages_with_the_same_layouts() -> None:
    assert len(PAIRS) >= 12, PAIRS  # every message tiltlink speaks (the SITL knows ModeCompleted as well)
    for name in PAIRS:
        assert getattr(theirs, name).size == _common(name).size, name
        assert getattr(theirs, name).name == getattr(ours, name).name


@pytest.mark.parametrize("name", PAIRS)
def test_encode_with_one_decode_with_the_other(name: str) -> None:
    full: Layout = getattr(ours, name)
    layout = _common(name)
    codec = getattr(theirs, name).codec

    @settings(max_examples=60, deadline=None)
    @given(values=_values(full))
    def both_ways(values: dict[str, Any]) -> None:
        common = {f.name: values[f.name] for f in layout.fields}
        assert _plain(codec.decode(full.encode(values))) == common  # what the SITL sends, as tiltlink reads it
        mine = layout.encode(common)
        other = codec.encode(dict(common))
        assert _plain(layout.decode(other)) == common
        assert other[: len(mine)] == mine  # the same bytes (theirs may append, as PX4 does)

    both_ways()


def test_a_float32_round_trip_is_exact_and_nan_survives_both() -> None:
    layout = ours.VEHICLE_ODOMETRY
    codec = theirs.VEHICLE_ODOMETRY.codec
    q = (math.nan, 0.1, -0.2, 0.3)
    back = codec.decode(layout.encode({"q": q}))["q"]
    assert math.isnan(back[0])
    assert tuple(back[1:]) == tuple(struct.unpack("<3f", struct.pack("<3f", *q[1:])))
    assert math.isnan(layout.decode(codec.encode({"q": q}))["q"][0])
