"""The flight log's record of a MAVLink frame (``WireRecord``), built from the unpacked payload.

``RecordBuilder.record(item)`` takes what the link's tap queued: a ``RawMessage`` (a frame the link only
unpacked, or skipped) or a pymavlink message (one it decoded). For a ``RawMessage`` the fields come straight
from the payload tuple through a per-type layout (field name, position in the tuple, array length), in the
message's declared field order, with the values pymavlink's ``to_dict`` gives (arrays as lists, char arrays as
text). It never builds the pymavlink message: that took about 20 us of the 30 us a recorded frame cost the
control thread (``bench.link_decode``), and most frames PX4 sends on the onboard link are ones the bridge only
records. Each layout carries a function compiled from it once (`fields_function`: one dict display, no loop
over the fields), 0.4 us per ATTITUDE_QUATERNION against 1.1 us for a loop over the layout, at 2-4
recorded frames per 1 kHz cycle. The records equal those of the decoded message (tested for every message of
the dialect).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from tiltlink.wire.mavlink import field_types, mavlink
from tiltlink.wire.mavlink_framing import RawMessage
from tiltlink.wire.record import WireRecord
from tiltlink.wire.signing import IFLAG_SIGNED, strip_signature

_new = tuple.__new__


class PayloadLayout(NamedTuple):
    """Where each field of one message type sits in its unpacked payload tuple (``FrameParser.unpack``)."""

    name: str
    #: per field in declared (XML) order: (field name, index in the tuple, array length (1: a scalar or text))
    fields: tuple[tuple[str, int, int], ...]
    types: dict[str, str]  # declared type per field (``tiltlink.wire.mavlink.field_types``)
    #: the unpacked payload tuple -> the fields as ``to_dict`` gives them (`fields_function`)
    decode: Callable[[tuple], dict[str, Any]]


def payload_layout(msg_id: int) -> PayloadLayout:
    """The layout of ``msg_id`` from pymavlink's class (wire order ``lengths``, ``orders`` to the XML order)."""
    cls = mavlink.mavlink_map[msg_id]
    lengths = cls.lengths  # per wire-order field: items in the unpacked tuple (char arrays are one bytes item)
    starts = [0] * len(lengths)
    for k in range(1, len(lengths)):
        starts[k] = starts[k - 1] + lengths[k - 1]
    fields = tuple((name, starts[o], lengths[o]) for name, o in zip(cls.fieldnames, cls.orders, strict=True))
    types = field_types(cls.__new__(cls))
    return PayloadLayout(cls.msgname, fields, types, fields_function(fields, types))


def _text(value: bytes) -> str:
    """A char array's text as pymavlink's ``to_dict`` gives it (up to the first NUL run at the end)."""
    return value.rstrip(b"\x00").decode(errors="backslashreplace").rstrip("\x00")


#: arrays up to this many items are written out item by item in `fields_function` (longer: one slice)
_UNROLL = 16


def fields_function(fields: tuple[tuple[str, int, int], ...], types: dict[str, str]) -> Callable[[tuple], dict]:
    """``values -> {field: value}`` for one layout (``PayloadLayout.fields``), compiled once from it: one dict
    display reading the tuple by position (``{"q1": v[1], "q": [v[7], v[8], v[9], v[10]]}``), char arrays
    through `_text`. The names are pymavlink's field names, written as string literals (``repr``)."""
    items = []
    for name, i, n in fields:
        if n > 1:
            value = f"[{', '.join(f'v[{k}]' for k in range(i, i + n))}]" if n <= _UNROLL else f"list(v[{i}:{i + n}])"
        elif types.get(name, "").startswith("char"):
            value = f"_text(v[{i}])"
        else:
            value = f"v[{i}]"
        items.append(f"{name!r}: {value}")
    source = f"lambda v: {{{', '.join(items)}}}"
    return eval(compile(source, "<payload fields>", "eval"), {"_text": _text, "list": list})  # type: ignore[no-any-return]


class RecordBuilder:
    """Turns the link tap's items into ``WireRecord``s; keeps the layouts it has built (one per message type)."""

    __slots__ = ("_layouts",)

    def __init__(self) -> None:
        self._layouts: dict[int, PayloadLayout] = {}

    def record(self, item: object) -> WireRecord:
        """The log record of a received or sent MAVLink message: its bytes without a signature block (the
        MAVLink spec keeps signatures out of logs) and its decoded fields."""
        if type(item) is RawMessage:
            layout = self._layouts.get(item.msg_id)
            if layout is None:
                layout = self._layouts[item.msg_id] = payload_layout(item.msg_id)
            frame = item.frame
            if frame[2] & IFLAG_SIGNED and frame[0] == 0xFD:  # (an unsigned frame, the usual one, as it is)
                frame = strip_signature(frame)
            # tuple.__new__: the NamedTuple's own constructor is a Python call, 0.2 us more per frame
            return _new(WireRecord, ("mavlink", item.msg_id, layout.name, item.src_system, item.src_component,
                                     frame, layout.decode(item.values), layout.types))  # fmt: skip
        return wire_record(item)


def wire_record(item: object) -> WireRecord:
    """The log record of one MAVLink message through its pymavlink message (decoded first if a ``RawMessage``):
    the reference ``RecordBuilder`` equals, and the path for messages the link decoded anyway."""
    m: Any = item.decoded() if type(item) is RawMessage else item
    fields = m.to_dict()
    fields.pop("mavpackettype", None)
    return WireRecord(
        "mavlink",
        m.get_msgId(),
        m.get_type(),
        m.get_srcSystem(),
        m.get_srcComponent(),
        strip_signature(bytes(m.get_msgbuf())),
        fields,
        field_types(m),
    )


__all__ = ["PayloadLayout", "RecordBuilder", "fields_function", "payload_layout", "wire_record"]
