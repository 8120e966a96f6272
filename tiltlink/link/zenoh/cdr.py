"""XCDR1 little-endian bodies of PX4's uORB messages, driven by message descriptions as data.

A ``MessageType`` lists its fields in ``.msg`` order as ``(name, type, count)`` (count 1 for a scalar, N for a
fixed array; constants are not serialized). ``compile`` turns it once into one ``struct`` format: each primitive
aligned to its own size counted from the first byte after the 4-byte encapsulation header (``00 01 00 00``,
CDR little endian), u64/f64 to 8, bool one byte, fixed arrays without a length. Decoding reads the body from
the front and ignores what follows (PX4 sends trailing bytes); a payload shorter than the header + body is a
``CdrError``. Encoding writes header + body exactly.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from typing import Any

HEADER = b"\x00\x01\x00\x00"  # encapsulation: CDR, little endian

#: CDR primitive -> (struct code, size = alignment)
PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1),
    "u8": ("B", 1),
    "i8": ("b", 1),
    "u16": ("H", 2),
    "i16": ("h", 2),
    "u32": ("I", 4),
    "i32": ("i", 4),
    "f32": ("f", 4),
    "u64": ("Q", 8),
    "i64": ("q", 8),
    "f64": ("d", 8),
}


class CdrError(ValueError):
    """A payload that is not this message type's CDR body."""


@dataclass(frozen=True)
class MessageType:
    """A uORB message as data: ROS type name (``px4_msgs::msg::dds_::<Name>_``) and fields in ``.msg`` order."""

    name: str  # e.g. "VehicleOdometry"
    fields: tuple[tuple[str, str, int], ...]
    codec: Codec = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "codec", Codec(self))

    @property
    def ros_type(self) -> str:
        return f"px4_msgs::msg::dds_::{self.name}_"

    @property
    def size(self) -> int:
        """Body size [bytes] (without the header)."""
        return self.codec.size


class Codec:
    """The compiled form of one ``MessageType``: ``decode(payload) -> dict``, ``encode(dict) -> payload``,
    and the fast forms ``unpack(payload) -> tuple`` (flat, in field order, arrays expanded) / ``pack(*values)``."""

    __slots__ = ("_names", "_slices", "_struct", "msg_name", "size")

    def __init__(self, msg: MessageType) -> None:
        fmt = ["<"]
        offset = 0
        slices: list[tuple[str, int, int]] = []  # name, first flat index, count
        flat = 0
        for name, kind, count in msg.fields:
            if kind not in PRIMITIVES:
                raise ValueError(f"{msg.name}.{name}: unknown CDR type {kind!r}")
            if count < 1:
                raise ValueError(f"{msg.name}.{name}: array length must be >= 1")
            code, size = PRIMITIVES[kind]
            pad = -offset % size
            if pad:
                fmt.append(f"{pad}x")
                offset += pad
            fmt.append(f"{count}{code}" if count > 1 else code)
            offset += size * count
            slices.append((name, flat, count))
            flat += count
        self._struct = struct.Struct("".join(fmt))
        self.size = self._struct.size
        self._slices = tuple(slices)
        self._names = tuple(n for n, _, _ in slices)
        self.msg_name = msg.name

    def unpack(self, payload: bytes | bytearray | memoryview) -> tuple[Any, ...]:
        """The body's values, flat in field order (arrays expanded). Trailing bytes are ignored."""
        if len(payload) < 4 + self.size:
            raise CdrError(f"{self.msg_name}: payload of {len(payload)} bytes, need {4 + self.size} (header + body)")
        if payload[1] != 1:  # encapsulation id 0x0001: CDR little endian
            raise CdrError(f"{self.msg_name}: encapsulation {bytes(payload[:2]).hex()} is not CDR little endian")
        return self._struct.unpack_from(payload, 4)

    def decode(self, payload: bytes | bytearray | memoryview) -> dict[str, Any]:
        values = self.unpack(payload)
        return {name: values[i] if n == 1 else list(values[i : i + n]) for name, i, n in self._slices}

    def pack(self, *values: Any) -> bytes:
        """Header + body from flat values in field order (arrays expanded)."""
        return HEADER + self._struct.pack(*values)

    def encode(self, message: dict[str, Any]) -> bytes:
        """Header + body from a dict (missing fields are 0 / False / zero arrays)."""
        flat: list[Any] = []
        for name, _i, n in self._slices:
            v = message.get(name, 0)
            if n == 1:
                flat.append(v)
            else:
                seq = list(v) if v != 0 else [0] * n
                if len(seq) != n:
                    raise CdrError(f"{self.msg_name}.{name}: expected {n} values, got {len(seq)}")
                flat.extend(seq)
        try:
            return self.pack(*flat)
        except struct.error as exc:
            raise CdrError(f"{self.msg_name}: {exc}") from None


__all__ = ["HEADER", "PRIMITIVES", "CdrError", "Codec", "MessageType"]
