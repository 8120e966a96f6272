"""DDS-XRCE object ids: 2 bytes on the wire, big endian, ``(number << 4) | kind`` (a 12-bit number, a 4-bit kind).

PX4's object numbers are build-specific (writers from the uORB id, readers 0x800 + an index), so code routes by
the names in CREATE, never by number. The agent, the client and the session have fixed ids (0xFFFD, 0xFFFE,
0xFFFF).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from tiltlink.wire.xrce.errors import XrceError


class ObjectKind(IntEnum):
    INVALID = 0x0
    PARTICIPANT = 0x1
    TOPIC = 0x2
    PUBLISHER = 0x3
    SUBSCRIBER = 0x4
    DATAWRITER = 0x5
    DATAREADER = 0x6
    REQUESTER = 0x7
    REPLIER = 0x8
    TYPE = 0xA
    QOSPROFILE = 0xB
    APPLICATION = 0xC
    AGENT = 0xD
    CLIENT = 0xE
    OTHER = 0xF


def kind_name(kind: int) -> str:
    try:
        return ObjectKind(kind).name
    except ValueError:
        return f"KIND_{kind:#x}"


@dataclass(frozen=True, slots=True)
class ObjectId:
    """``number``: 0..0xFFF; ``kind``: 0..0xF (an ``ObjectKind`` value; 9 is unassigned but representable)."""

    number: int
    kind: int

    def __post_init__(self) -> None:
        if not 0 <= self.number <= 0xFFF or not 0 <= self.kind <= 0xF:
            raise XrceError(f"object id number {self.number:#x} / kind {self.kind:#x} out of range (12 / 4 bits)")

    @property
    def raw(self) -> int:
        return (self.number << 4) | self.kind

    def to_bytes(self) -> bytes:
        return self.raw.to_bytes(2, "big")

    @classmethod
    def from_raw(cls, raw: int) -> ObjectId:
        if not 0 <= raw <= 0xFFFF:
            raise XrceError(f"object id {raw:#x} is not 16 bits")
        return cls(raw >> 4, raw & 0xF)

    @classmethod
    def from_bytes(cls, data: bytes) -> ObjectId:
        if len(data) != 2:
            raise XrceError(f"object id needs 2 bytes, got {len(data)}")
        return cls.from_raw(int.from_bytes(data, "big"))

    def __str__(self) -> str:
        return f"{kind_name(self.kind)}#{self.number:#05x}"


AGENT_OBJECT = ObjectId.from_raw(0xFFFD)  # the target of a ping (GET_INFO)
CLIENT_OBJECT = ObjectId.from_raw(0xFFFE)  # the target of the DELETE that ends a session
SESSION_OBJECT = ObjectId.from_raw(0xFFFF)
