"""Typed submessage payloads <-> framed ``Submessage``: which class goes with which submessage id and flags.

Encoding always sets the little-endian flag (as PX4 does); decoding honours either endianness.
"""

from __future__ import annotations

from collections.abc import Iterable

from tiltlink.wire.xrce.cursor import Reader, Writer
from tiltlink.wire.xrce.data_payloads import AckNack, Data, Fragment, Heartbeat, ReadData, WriteData
from tiltlink.wire.xrce.entity_payloads import Create
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.message import (
    FLAG_LITTLE_ENDIAN,
    MessageHeader,
    Submessage,
    SubmessageId,
    encode_message,
)
from tiltlink.wire.xrce.session_payloads import (
    CreateClient,
    Delete,
    GetInfo,
    Info,
    Status,
    StatusAgent,
    Timestamp,
    TimestampReply,
)

Payload = (
    CreateClient | StatusAgent | Create | GetInfo | Info | Delete | Status | WriteData | ReadData | Data | AckNack
    | Heartbeat | Fragment | Timestamp | TimestampReply
)  # fmt: skip

_ID_OF: dict[type, SubmessageId] = {
    CreateClient: SubmessageId.CREATE_CLIENT,
    Create: SubmessageId.CREATE,
    GetInfo: SubmessageId.GET_INFO,
    Delete: SubmessageId.DELETE,
    StatusAgent: SubmessageId.STATUS_AGENT,
    Status: SubmessageId.STATUS,
    Info: SubmessageId.INFO,
    WriteData: SubmessageId.WRITE_DATA,
    ReadData: SubmessageId.READ_DATA,
    Data: SubmessageId.DATA,
    AckNack: SubmessageId.ACKNACK,
    Heartbeat: SubmessageId.HEARTBEAT,
    Fragment: SubmessageId.FRAGMENT,
    Timestamp: SubmessageId.TIMESTAMP,
    TimestampReply: SubmessageId.TIMESTAMP_REPLY,
}
_FLAGGED = {SubmessageId.CREATE, SubmessageId.WRITE_DATA, SubmessageId.DATA, SubmessageId.FRAGMENT}
_CLASS_OF = {sub_id: cls for cls, sub_id in _ID_OF.items()}


def decode_payload(sub: Submessage) -> Payload:
    """The typed payload of ``sub``; ``XrceError`` for an unknown id or a payload that does not parse."""
    cls = _CLASS_OF.get(sub.id)  # type: ignore[call-overload]
    if cls is None:
        raise XrceError(f"submessage id {sub.id} is not one the agent handles")
    r = Reader(sub.payload, little=sub.little_endian)
    payload: Payload = cls.decode(r, sub.flags) if sub.id in _FLAGGED else cls.decode(r)
    return payload


def _payload_flags(payload: Payload) -> int:
    if isinstance(payload, Create | Fragment):
        return payload.flags
    if isinstance(payload, WriteData | Data):
        return payload.data_format
    return 0


def encode_payload(payload: Payload) -> Submessage:
    w = Writer()
    payload.encode(w)
    return Submessage(_ID_OF[type(payload)], FLAG_LITTLE_ENDIAN | _payload_flags(payload), w.bytes())


def encode_datagram(header: MessageHeader, payloads: Iterable[Payload | Submessage], pad_end: bool = False) -> bytes:
    """One datagram: ``header`` and the submessages (typed payloads are encoded, framed ones kept as they are)."""
    subs = [p if isinstance(p, Submessage) else encode_payload(p) for p in payloads]
    return encode_message(header, subs, pad_end)
