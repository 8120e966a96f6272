"""DDS-XRCE 1.0 message framing: one UDP datagram is one message.

Message header: ``session_id u8 | stream_id u8 | seq u16 LE`` and a 4-byte client key only when
``session_id < 0x80`` (PX4 uses 0x81 in session, so no key travels and the agent ties the session to the UDP
source address; messages before the session, ping and CREATE_CLIENT, use 0x80). Then submessages, each starting
4-aligned from the message start: ``id u8 | flags u8 | length u16 LE | payload``; flag bit 0 = little endian.
Padding bytes between submessages are not zeroed by PX4, so decoding never looks at them.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum

from tiltlink.wire.xrce.errors import XrceError

SESSION_NONE_WITH_KEY = 0x00
SESSION_NONE_WITHOUT_KEY = 0x80  # PX4's messages outside a session (ping, CREATE_CLIENT)
SESSION_KEY_THRESHOLD = 0x80  # session ids below this carry the 4-byte client key

STREAM_NONE = 0x00  # session control: STATUS_AGENT, ACKNACK, HEARTBEAT, TIMESTAMP(_REPLY), GET_INFO/INFO
STREAM_BEST_EFFORT = 0x01
STREAM_RELIABLE = 0x80

FLAG_LITTLE_ENDIAN = 0x01
HEADER_SIZE = 4
SUBHEADER_SIZE = 4
MAX_SUBMESSAGE_PAYLOAD = 0xFFFF


class SubmessageId(IntEnum):
    CREATE_CLIENT = 0
    CREATE = 1
    GET_INFO = 2
    DELETE = 3
    STATUS_AGENT = 4
    STATUS = 5
    INFO = 6
    WRITE_DATA = 7
    READ_DATA = 8
    DATA = 9
    ACKNACK = 10
    HEARTBEAT = 11
    RESET = 12
    FRAGMENT = 13
    TIMESTAMP = 14
    TIMESTAMP_REPLY = 15


def is_reliable_stream(stream_id: int) -> bool:
    return stream_id >= STREAM_RELIABLE


def is_best_effort_stream(stream_id: int) -> bool:
    return STREAM_BEST_EFFORT <= stream_id < STREAM_RELIABLE


@dataclass(frozen=True, slots=True)
class MessageHeader:
    """``client_key``: 4 bytes, present exactly when ``session_id < 0x80``."""

    session_id: int
    stream_id: int
    seq: int
    client_key: bytes | None = None

    def __post_init__(self) -> None:
        for name, value, top in (("session_id", self.session_id, 0xFF), ("stream_id", self.stream_id, 0xFF)):
            if not 0 <= value <= top:
                raise XrceError(f"{name} {value} out of range 0..{top}")
        if not 0 <= self.seq <= 0xFFFF:
            raise XrceError(f"sequence number {self.seq} out of range 0..65535")
        needs_key = self.session_id < SESSION_KEY_THRESHOLD
        if needs_key != (self.client_key is not None) or (self.client_key is not None and len(self.client_key) != 4):
            raise XrceError(
                f"session id {self.session_id:#04x} {'needs' if needs_key else 'carries no'} 4-byte client key,"
                f" got {self.client_key!r}"
            )

    @property
    def size(self) -> int:
        return HEADER_SIZE + (4 if self.client_key is not None else 0)

    def to_bytes(self) -> bytes:
        return struct.pack("<BBH", self.session_id, self.stream_id, self.seq) + (self.client_key or b"")


@dataclass(frozen=True, slots=True)
class Submessage:
    """One submessage as framed: the payload is still serialized (see ``codec`` for typed payloads)."""

    id: int
    flags: int
    payload: bytes

    def __post_init__(self) -> None:
        if not 0 <= self.id <= 0xFF or not 0 <= self.flags <= 0xFF:
            raise XrceError(f"submessage id {self.id} / flags {self.flags} out of range")
        if len(self.payload) > MAX_SUBMESSAGE_PAYLOAD:
            raise XrceError(f"submessage payload of {len(self.payload)} bytes exceeds the 16-bit length")

    @property
    def little_endian(self) -> bool:
        return bool(self.flags & FLAG_LITTLE_ENDIAN)

    def to_bytes(self) -> bytes:
        return struct.pack("<BBH", self.id, self.flags, len(self.payload)) + self.payload


@dataclass(frozen=True, slots=True)
class Message:
    header: MessageHeader
    submessages: tuple[Submessage, ...]


def decode_header(datagram: bytes) -> MessageHeader:
    if len(datagram) < HEADER_SIZE:
        raise XrceError(f"datagram of {len(datagram)} bytes is shorter than the 4-byte message header")
    session_id, stream_id, seq = struct.unpack_from("<BBH", datagram)
    key = None
    if session_id < SESSION_KEY_THRESHOLD:
        if len(datagram) < HEADER_SIZE + 4:
            raise XrceError(f"session id {session_id:#04x} needs a client key, datagram is {len(datagram)} bytes")
        key = bytes(datagram[4:8])
    return MessageHeader(session_id, stream_id, seq, key)


def decode_submessages(data: bytes, start: int = 0) -> tuple[Submessage, ...]:
    """The submessages of ``data[start:]``, each 4-aligned relative to ``data``'s start. Fewer than 4 bytes left
    after alignment is trailing padding; a length past the end raises ``XrceError``."""
    out: list[Submessage] = []
    pos = start
    end = len(data)
    while True:
        pos += (-pos) % 4
        if end - pos < SUBHEADER_SIZE:
            return tuple(out)
        sub_id, flags, length = struct.unpack_from("<BBH", data, pos)
        pos += SUBHEADER_SIZE
        if pos + length > end:
            name = SubmessageId(sub_id).name if sub_id in SubmessageId._value2member_map_ else str(sub_id)
            raise XrceError(
                f"submessage {name} at offset {pos - SUBHEADER_SIZE}: length {length} runs past the datagram's end"
                f" ({end - pos} bytes left)"
            )
        out.append(Submessage(sub_id, flags, bytes(data[pos : pos + length])))
        pos += length


def decode_message(datagram: bytes) -> Message:
    header = decode_header(datagram)
    return Message(header, decode_submessages(datagram, header.size))


def encode_submessages(submessages: Iterable[Submessage], start: int = 0) -> bytes:
    """Submessages laid out from offset ``start`` of a message (zero padding to 4 before each but the first)."""
    buf = bytearray()
    for sub in submessages:
        buf.extend(b"\0" * ((-(start + len(buf))) % 4))
        buf.extend(sub.to_bytes())
    return bytes(buf)


def encode_message(header: MessageHeader, submessages: Iterable[Submessage], pad_end: bool = False) -> bytes:
    """A whole datagram. ``pad_end``: pad it to a multiple of 4 as PX4's client does; PX4 also accepts it without
    (the padding after the last submessage carries nothing)."""
    data = header.to_bytes()
    data += encode_submessages(submessages, len(data))
    return data + b"\0" * ((-len(data)) % 4) if pad_end else data
