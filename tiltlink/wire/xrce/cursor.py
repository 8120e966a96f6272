"""Bounded XCDR reading and writing of one submessage payload (the part of CDR DDS-XRCE 1.0 uses).

Alignment is counted from the start of the buffer: a submessage payload starts 4-aligned in its message and a
binary entity blob is serialized into a buffer of its own (as eProsima's client does), so "from the buffer start"
is right for both as long as nothing needs more than 4-byte alignment relative to the message (only the 64-bit
QoS fields do, and they sit inside blobs). Every read past the end raises ``XrceError`` naming the field.
"""

from __future__ import annotations

import struct

from tiltlink.wire.xrce.errors import XrceError

_FORMATS = {"u8": "B", "i8": "b", "u16": "H", "i16": "h", "u32": "I", "i32": "i", "u64": "Q", "i64": "q"}


class Reader:
    """Reads ``data`` front to back; ``little``: the submessage's endianness flag."""

    __slots__ = ("data", "little", "pos")

    def __init__(self, data: bytes, little: bool = True) -> None:
        self.data = bytes(data)
        self.little = little
        self.pos = 0

    @property
    def remaining(self) -> int:
        return len(self.data) - self.pos

    def align(self, n: int) -> None:
        self.pos += (-self.pos) % n

    def take(self, n: int, what: str) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise XrceError(f"{what}: needs {n} bytes at offset {self.pos}, {max(self.remaining, 0)} left")
        out = self.data[self.pos : self.pos + n]
        self.pos += n
        return out

    def _num(self, kind: str, what: str) -> int:
        fmt = _FORMATS[kind]
        size = struct.calcsize(fmt)
        self.align(size)
        raw = self.take(size, what)
        return int(struct.unpack(("<" if self.little else ">") + fmt, raw)[0])

    def u8(self, what: str) -> int:
        return self._num("u8", what)

    def u16(self, what: str) -> int:
        return self._num("u16", what)

    def i16(self, what: str) -> int:
        return self._num("i16", what)

    def u32(self, what: str) -> int:
        return self._num("u32", what)

    def i32(self, what: str) -> int:
        return self._num("i32", what)

    def u64(self, what: str) -> int:
        return self._num("u64", what)

    def boolean(self, what: str) -> bool:
        value = self.u8(what)
        if value > 1:
            raise XrceError(f"{what}: boolean byte {value:#04x} (0 or 1 expected)")
        return value == 1

    def octets(self, what: str) -> bytes:
        """A CDR ``sequence<octet>``: u32 length, then the bytes."""
        return self.take(self.u32(f"{what} length"), what)

    def string(self, what: str) -> str:
        """A CDR string: u32 length including the terminating NUL, the bytes, the NUL."""
        raw = self.take(self.u32(f"{what} length"), what)
        if raw.endswith(b"\0"):
            raw = raw[:-1]
        elif raw:
            raise XrceError(f"{what}: string of {len(raw)} bytes without its terminating NUL")
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise XrceError(f"{what}: not UTF-8 ({exc.reason} at byte {exc.start})") from None

    def optional_string(self, what: str) -> str | None:
        return self.string(what) if self.boolean(f"{what} present") else None

    def finish(self, what: str) -> None:
        """Bytes left after the last field are allowed (padding, newer fields); nothing to check but kept as the
        one place a stricter rule would go."""
        del what


class Writer:
    """Builds a little-endian payload with zero padding."""

    __slots__ = ("buf",)

    def __init__(self) -> None:
        self.buf = bytearray()

    def align(self, n: int) -> None:
        self.buf.extend(b"\0" * ((-len(self.buf)) % n))

    def raw(self, data: bytes) -> None:
        self.buf.extend(data)

    def _num(self, kind: str, value: int) -> None:
        fmt = _FORMATS[kind]
        self.align(struct.calcsize(fmt))
        try:
            self.buf.extend(struct.pack("<" + fmt, value))
        except struct.error as exc:
            raise XrceError(f"{value!r} does not fit a {kind}: {exc}") from None

    def u8(self, value: int) -> None:
        self._num("u8", value)

    def u16(self, value: int) -> None:
        self._num("u16", value)

    def i16(self, value: int) -> None:
        self._num("i16", value)

    def u32(self, value: int) -> None:
        self._num("u32", value)

    def i32(self, value: int) -> None:
        self._num("i32", value)

    def u64(self, value: int) -> None:
        self._num("u64", value)

    def boolean(self, value: bool) -> None:
        self.u8(1 if value else 0)

    def octets(self, data: bytes) -> None:
        self.u32(len(data))
        self.raw(data)

    def string(self, text: str) -> None:
        data = text.encode("utf-8") + b"\0"
        self.u32(len(data))
        self.raw(data)

    def optional_string(self, text: str | None) -> None:
        self.boolean(text is not None)
        if text is not None:
            self.string(text)

    def bytes(self) -> bytes:
        return bytes(self.buf)
