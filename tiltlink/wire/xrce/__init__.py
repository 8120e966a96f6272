"""DDS-XRCE 1.0 (the protocol of PX4's uXRCE-DDS bridge), as pure codecs and stream state: no sockets, no clock.

Modules: ``message`` (datagram = header + 4-aligned submessages), ``session_payloads`` (CREATE_CLIENT,
STATUS_AGENT, GET_INFO / INFO, DELETE, STATUS, TIMESTAMP / TIMESTAMP_REPLY), ``entity_payloads`` (CREATE) and
``entity_binary`` (the binary entity blobs), ``data_payloads`` (READ_DATA, WRITE_DATA, DATA, ACKNACK, HEARTBEAT,
FRAGMENT), ``codec`` (typed payload <-> framed submessage), ``objects`` (object ids), ``seqnum`` (16-bit serial
numbers), ``streams`` (reliable and best-effort stream state), ``fragments`` (reassembly), ``timesync``.
Every decoding failure is an ``XrceError``.
"""

from tiltlink.wire.xrce.codec import Payload, decode_payload, encode_datagram, encode_payload
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.message import Message, MessageHeader, Submessage, SubmessageId, decode_message

__all__ = [
    "Message",
    "MessageHeader",
    "Payload",
    "Submessage",
    "SubmessageId",
    "XrceError",
    "decode_message",
    "decode_payload",
    "encode_datagram",
    "encode_payload",
]
