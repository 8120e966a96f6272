"""XCDR1 little-endian bodies of PX4's uORB messages, driven by message descriptions as data.

A description is the field part of a PX4 ``.msg`` file: ``<type>[<N>] <name>`` items in ``.msg`` order, one per
line or several separated by ``;``; comments (``#``) and constants (``<type> NAME = value``) are skipped, as
neither is serialized. :class:`Layout` compiles it once into a single :class:`struct.Struct` (one ``unpack_from``
per sample: the hot path of both links): each primitive aligned to its own size (8 for u64/i64/f64) counted from
the body's first byte, fixed arrays without a length prefix, bool one byte, explicit pad bytes, no padding after
the last field. Only the fixed-size types PX4's bridged messages use are known (no strings, sequences or nested
types).

Two framings carry the same body:

- Zenoh (rmw_zenoh, as PX4 sends it): the 4-byte encapsulation header ``00 01 00 00`` (CDR little endian), the
  body, then whatever the sender appended (PX4 appends a few dozen bytes of uninitialized memory):
  :meth:`Layout.pack`, :meth:`Layout.encode`, :meth:`Layout.unpack`, :meth:`Layout.decode`.
- DDS-XRCE (PX4's uXRCE-DDS client): the body alone, inside a WRITE_DATA / DATA submessage:
  :meth:`Layout.pack_body`, :meth:`Layout.encode_body`, :meth:`Layout.unpack_body`, :meth:`Layout.decode_body`.

Decoding reads the body from the front and ignores trailing bytes; a buffer shorter than the body (PX4's
deserializer would read past its end) or another encapsulation raises :class:`CdrError`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["CDR_LE_HEADER", "PRIMITIVES", "Buffer", "CdrError", "Field", "Layout", "parse_fields"]

Buffer = bytes | bytearray | memoryview

CDR_LE_HEADER = b"\x00\x01\x00\x00"
"""The encapsulation header of a Zenoh payload (and the only one read): CDR, little endian, no options."""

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
    """A buffer that is not this message (too short, another encapsulation) or values that do not fit it."""


@dataclass(frozen=True)
class Field:
    """One field of a message: ``.msg`` type name, field name, fixed array length (0: a scalar)."""

    type: str
    name: str
    count: int = 0


def parse_fields(text: str) -> tuple[Field, ...]:
    """The fields of a ``.msg`` text, in order (comments, blank items and constants skipped)."""
    fields: list[Field] = []
    for raw_line in text.splitlines():
        for raw in raw_line.split("#", 1)[0].split(";"):
            item = raw.strip()
            if not item or "=" in item:
                continue
            parts = item.split()
            if len(parts) != 2:
                raise ValueError(f"cannot read field {raw!r}")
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
    """One message's XCDR1 layout, compiled from its fields: packs and unpacks bodies and Zenoh payloads.

    The flat forms (``pack*`` / ``unpack*``) take and give the values in field order with arrays expanded; the
    dict forms (``encode*`` / ``decode*``) map field names to values (arrays as tuples).
    """

    __slots__ = ("_slots", "_struct", "fields", "name", "names", "offsets", "size")

    def __init__(self, name: str, fields: tuple[Field, ...] | str) -> None:
        """``name``: the message type (e.g. ``VehicleOdometry``); ``fields``: :class:`Field` s or a ``.msg`` text."""
        self.name = name
        self.fields: tuple[Field, ...] = parse_fields(fields) if isinstance(fields, str) else tuple(fields)
        self.names: tuple[str, ...] = tuple(f.name for f in self.fields)
        if len(set(self.names)) != len(self.names):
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
        """Field name -> offset in the body [bytes]."""
        self.size: int = pos
        """Body size [bytes] (CDR ends where the last field does)."""
        self._struct = struct.Struct("".join(fmt))
        self._slots = tuple((f.name, f.count, f.type) for f in self.fields)

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {len(self.fields)} fields, {self.size} B)"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Layout) and (self.name, self.fields) == (other.name, other.fields)

    def __hash__(self) -> int:
        return hash((self.name, self.fields))

    # -- the body alone (DDS-XRCE) -------------------------------------------------------------------------
    def pack_body(self, *values: Any) -> bytes:
        """The body from flat values in field order (arrays expanded). Raises CdrError if they do not fit."""
        try:
            return self._struct.pack(*values)
        except (struct.error, OverflowError) as exc:
            raise CdrError(f"{self.name}: {exc}") from None

    def unpack_body(self, data: Buffer, offset: int = 0) -> tuple[Any, ...]:
        """Flat values of the body starting at ``offset``; bytes after it are ignored."""
        if len(data) - offset < self.size:
            raise CdrError(f"{self.name}: {len(data) - offset} bytes, the body needs {self.size}")
        return self._struct.unpack_from(data, offset)

    def encode_body(self, values: Mapping[str, Any]) -> bytes:
        """The body from ``{field: value}``; missing fields are zero, an array must have its exact length."""
        flat: list[Any] = []
        for name, count, typ in self._slots:
            v = values.get(name)
            if count:
                items = [0] * count if v is None else list(v)
                if len(items) != count:
                    raise CdrError(f"{self.name}.{name}: {len(items)} items for an array of {count}")
                flat.extend(_plain(x, typ) for x in items)
            else:
                flat.append(_plain(0 if v is None else v, typ))
        return self.pack_body(*flat)

    def decode_body(self, data: Buffer, offset: int = 0) -> dict[str, Any]:
        """``{field: value}`` (arrays as tuples) of the body starting at ``offset``."""
        return self.as_dict(self.unpack_body(data, offset))

    def as_dict(self, flat: tuple[Any, ...]) -> dict[str, Any]:
        """Flat values (as :meth:`unpack_body` gives them) -> ``{field: value}``."""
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

    def flat_indexes(self, names: Sequence[str]) -> tuple[int, ...]:
        """Where each of ``names`` (scalar fields) sits in the flat values of :meth:`unpack_body`."""
        where: dict[str, int] = {}
        i = 0
        for name, count, _ in self._slots:
            where[name] = i
            i += max(count, 1)
        try:
            return tuple(where[n] for n in names)
        except KeyError as exc:
            raise CdrError(f"{self.name}: no field {exc.args[0]!r}") from None

    def defaults(self) -> dict[str, Any]:
        """Every field at zero / False (arrays as tuples)."""
        return self.as_dict(self._struct.unpack(bytes(self._struct.size)))

    # -- header + body (Zenoh) -----------------------------------------------------------------------------
    def pack(self, *values: Any) -> bytes:
        """Header + body from flat values in field order."""
        return CDR_LE_HEADER + self.pack_body(*values)

    def unpack(self, payload: Buffer) -> tuple[Any, ...]:
        """Flat values of a header + body payload; trailing bytes are ignored."""
        if len(payload) < 4 + self.size:
            raise CdrError(f"{self.name}: {len(payload)} bytes, need at least {4 + self.size} (header + body)")
        if payload[0] != 0x00 or payload[1] != 0x01:
            raise CdrError(f"{self.name}: encapsulation {bytes(payload[:2]).hex()} is not CDR little endian (0001)")
        return self._struct.unpack_from(payload, 4)

    def encode(self, values: Mapping[str, Any], trailing: bytes = b"") -> bytes:
        """Header + body (+ ``trailing`` bytes, as PX4 appends)."""
        return CDR_LE_HEADER + self.encode_body(values) + trailing

    def decode(self, payload: Buffer) -> dict[str, Any]:
        """Header + body -> ``{field: value}`` (arrays as tuples)."""
        return self.as_dict(self.unpack(payload))


def _plain(x: Any, typ: str) -> Any:
    """A value as struct wants it for ``typ``: bools as bool, integers as int (exact), floats as float."""
    if typ == "bool":
        return bool(x)
    if typ.startswith("float"):
        return float(x)
    if isinstance(x, float) and (not math.isfinite(x) or x != int(x)):
        raise CdrError(f"{x!r} is not an integer")
    return int(x)
