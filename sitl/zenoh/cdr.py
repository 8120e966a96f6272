"""A CDR (XCDR1, little endian) codec for flat PX4 uORB messages, driven by message descriptions as data.

A description is the field part of a ROS 2 / PX4 ``.msg`` file: one ``<type>[<N>] <name>`` per line, comments
(``#``) and constants (``<type> NAME = value``) ignored, as PX4's .msg files are written. It is compiled once
into a single :class:`struct.Struct`: each primitive aligned to its own size (8 for u64/i64/f64), counted from
the first byte after the 4-byte encapsulation header, fixed arrays without a length prefix, bool one byte, with
explicit pad bytes. Only the fixed-size types PX4 uses in these messages are known (no strings, no sequences,
no nested types).

On the wire (rmw_zenoh, as PX4 sends it): ``00 01 00 00`` (CDR little endian), then the body, then whatever
the sender appended (PX4 sends about two dozen bytes of uninitialized memory after the body). :meth:`Layout.decode`
reads the body from the front and ignores what follows; a payload shorter than header + body, or with another
encapsulation, raises :class:`CdrError`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["CDR_LE_HEADER", "PRIMITIVES", "CdrError", "Field", "Layout", "parse_fields"]

CDR_LE_HEADER = b"\x00\x01\x00\x00"
"""The encapsulation header PX4 sends (and the only one this codec reads): CDR, little endian, no options."""

PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1),
    "byte": ("B", 1),
    "char": ("B", 1),
    "uint8": ("B", 1),
    "int8": ("b", 1),
    "uint16": ("H", 2),
    "int16": ("h", 2),
    "uint32": ("I", 4),
    "int32": ("i", 4),
    "uint64": ("Q", 8),
    "int64": ("q", 8),
    "float32": ("f", 4),
    "float64": ("d", 8),
}
""".msg primitive type -> (struct code, size = alignment in XCDR1) [bytes]."""


class CdrError(ValueError):
    """A payload that is not this message (too short, another encapsulation) or values that do not fit it."""


@dataclass(frozen=True)
class Field:
    """One field of a message: ``.msg`` type name, field name, fixed array length (0: a scalar)."""

    type: str
    name: str
    count: int = 0


def parse_fields(text: str) -> tuple[Field, ...]:
    """The fields of a ``.msg`` text, in order (comments, blank lines and constants skipped)."""
    fields: list[Field] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line or "=" in line:
            continue
        parts = line.split()
        if len(parts) != 2:
            raise ValueError(f"cannot read field line {raw!r}")
        type_text, name = parts
        count = 0
        if type_text.endswith("]"):
            type_text, _, n = type_text[:-1].partition("[")
            if not n.isdigit() or int(n) < 1:
                raise ValueError(f"{name}: only fixed arrays [N >= 1] are supported, got {parts[0]!r}")
            count = int(n)
        if type_text not in PRIMITIVES:
            raise ValueError(f"{name}: unsupported type {type_text!r}")
        fields.append(Field(type_text, name, count))
    return tuple(fields)


class Layout:
    """One message's CDR layout, compiled from its fields; encodes dicts and decodes payloads."""

    def __init__(self, name: str, fields: tuple[Field, ...] | str) -> None:
        """``fields``: :class:`Field` objects or a ``.msg`` text (see :func:`parse_fields`)."""
        self.name = name
        self.fields: tuple[Field, ...] = parse_fields(fields) if isinstance(fields, str) else tuple(fields)
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{name}: duplicate field names")
        fmt = ["<"]
        offsets: dict[str, int] = {}
        pos = 0
        for f in self.fields:
            code, size = PRIMITIVES[f.type]
            pad = -pos % size
            if pad:
                fmt.append(f"{pad}x")
                pos += pad
            offsets[f.name] = pos
            n = max(f.count, 1)
            fmt.append(f"{n}{code}" if n > 1 else code)
            pos += n * size
        self.offsets: dict[str, int] = offsets
        """Field name -> offset in the body (after the header) [bytes]."""
        self.size = pos
        """Body size [bytes] (no trailing padding: CDR ends where the last field does)."""
        self._struct = struct.Struct("".join(fmt))
        self._slots = tuple((f.name, f.count, f.type) for f in self.fields)

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {len(self.fields)} fields, {self.size} B)"

    def defaults(self) -> dict[str, Any]:
        """Every field at zero / False (arrays as tuples)."""
        out: dict[str, Any] = {}
        for name, count, typ in self._slots:
            zero: Any = False if typ == "bool" else (0.0 if typ.startswith("float") else 0)
            out[name] = tuple([zero] * count) if count else zero
        return out

    def encode_body(self, values: Mapping[str, Any]) -> bytes:
        """The body alone; missing fields are zero. Raises CdrError for values that do not fit their types."""
        flat: list[Any] = []
        for name, count, typ in self._slots:
            v = values.get(name)
            if count:
                items = list(v) if v is not None else []
                if len(items) > count:
                    raise CdrError(f"{self.name}.{name}: {len(items)} items for an array of {count}")
                items += [0] * (count - len(items))
                flat.extend(_plain(x, typ) for x in items)
            else:
                flat.append(_plain(0 if v is None else v, typ))
        try:
            return self._struct.pack(*flat)
        except (struct.error, OverflowError) as exc:
            raise CdrError(f"{self.name}: {exc}") from None

    def encode(self, values: Mapping[str, Any], trailing: bytes = b"") -> bytes:
        """Header + body (+ ``trailing`` bytes, as PX4 appends)."""
        return CDR_LE_HEADER + self.encode_body(values) + trailing

    def decode(self, payload: bytes | bytearray | memoryview) -> dict[str, Any]:
        """Header + body -> {field: value} (arrays as tuples); bytes after the body are ignored."""
        data = bytes(payload)
        if len(data) < 4 + self.size:
            raise CdrError(f"{self.name}: {len(data)} bytes, need at least {4 + self.size} (header + body)")
        if data[0] != 0x00 or data[1] != 0x01:
            raise CdrError(f"{self.name}: encapsulation {data[:2].hex()} is not CDR little endian (0001)")
        flat = self._struct.unpack_from(data, 4)
        out: dict[str, Any] = {}
        i = 0
        for name, count, _ in self._slots:
            if count:
                out[name] = tuple(flat[i : i + count])
                i += count
            else:
                out[name] = flat[i]
                i += 1
        return out


def _plain(x: Any, typ: str) -> Any:
    """A value as struct wants it for ``typ``: bools as bool, integers as int (exact), floats as float."""
    if typ == "bool":
        return bool(x)
    if typ.startswith("float"):
        return float(x)
    if isinstance(x, float):
        if not math.isfinite(x) or x != int(x):
            raise CdrError(f"{x!r} is not an integer")
        return int(x)
    return int(x)
