"""The SITL's own MAVLink 2 framing for its hot path: struct packing + X.25 checksum, no message objects.

It stands in for PX4's simulator side and imports nothing from tiltlink. pymavlink (set up in ``sitl.mav``)
stays the reference: every layout and CRC_EXTRA comes from its message classes, and ``FrameEncoder.frame``
gives the same bytes as pymavlink's ``MAVLink.send`` (tested). Anything the fast reader does not recognize
(another message, MAVLink 1, a signed frame, a bad checksum, a partial frame) is left to pymavlink's parser,
so bad-input handling is unchanged.
"""

from __future__ import annotations

# MAVLink's X.25 checksum (CRC-16/MCRF4XX) in C, ``mcrf4xx(data, initial=0xFFFF) -> int``: the function pymavlink
# itself uses when fastcrc is importable (a declared dependency), so the SITL's framing and pymavlink's agree
# by construction; equal to pymavlink's pure-Python x25crc (tested).
from fastcrc.crc16 import mcrf4xx

from sitl.mav import mavlink

__all__ = ["ActuatorMessage", "FrameEncoder", "Outbox", "split_actuator_frames"]


class Outbox:
    """File-like sink for pymavlink's ``MAVLink.send`` (which also advances the sequence number): the bytes
    collect in ``buf`` until the caller sends them."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def write(self, data: bytes) -> None:
        self.buf += data


class FrameEncoder:
    """One message type packed into an unsigned MAVLink 2 frame from its payload values in wire order.

    Replaces building a pymavlink message and ``MAVLink.send`` (generic ``_pack``: header object, bytearray,
    Python CRC accumulate). Wire order is pymavlink's ``ordered_fieldnames`` with arrays flattened; trailing zero
    bytes of the payload are truncated (at least one byte kept) as pymavlink does.
    """

    __slots__ = ("_extra", "_id", "_pack", "msg_id")

    def __init__(self, msg_id: int) -> None:
        cls = mavlink.mavlink_map[msg_id]
        self.msg_id = msg_id
        self._pack = cls.unpacker.pack
        self._extra = bytes((cls.crc_extra,))
        self._id = msg_id.to_bytes(3, "little")

    def frame(self, values: tuple, seq: int, src_system: int, src_component: int) -> bytes:
        payload = self._pack(*values).rstrip(b"\x00") or b"\x00"
        body = bytes((len(payload), 0, 0, seq, src_system, src_component)) + self._id + payload
        crc = mcrf4xx(body + self._extra)
        return b"\xfd" + body + bytes((crc & 0xFF, crc >> 8))


class ActuatorMessage:
    """A HIL_ACTUATOR_CONTROLS read by ``split_actuator_frames``: what ``SimServer`` asks of pymavlink's message."""

    __slots__ = ("controls", "flags", "mode", "src_component", "src_system", "time_usec")

    def __init__(self, values: tuple, src_system: int, src_component: int) -> None:
        self.time_usec = values[0]
        self.flags = values[1]
        self.controls = values[2:18]
        self.mode = values[18]
        self.src_system = src_system
        self.src_component = src_component

    def get_type(self) -> str:
        return "HIL_ACTUATOR_CONTROLS"

    def get_srcSystem(self) -> int:
        return self.src_system

    def get_srcComponent(self) -> int:
        return self.src_component


_ACT = mavlink.mavlink_map[mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS]
_ACT_UNPACK = _ACT.unpacker.unpack
_ACT_SIZE = _ACT.unpacker.size  # 81: <QQ16fB
_ACT_EXTRA = bytes((_ACT.crc_extra,))
_ACT_ID = mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS.to_bytes(3, "little")


def split_actuator_frames(data: bytes) -> tuple[list[ActuatorMessage], int]:
    """The leading run of complete, valid, unsigned MAVLink 2 HIL_ACTUATOR_CONTROLS frames in ``data``.

    Returns the messages and how many bytes they took; the rest (from the first byte that is not such a frame)
    is for pymavlink's parser. Replaces ``MAVLink.parse_buffer`` (a per-byte state machine, a Python CRC and a
    message object) for the one message the simulator receives every step; the checksum is checked the same.
    """
    out: list[ActuatorMessage] = []
    i, n = 0, len(data)
    while n - i >= 12 and data[i] == 0xFD and data[i + 2] == 0 and data[i + 7 : i + 10] == _ACT_ID:
        plen = data[i + 1]
        end = i + 10 + plen
        if plen > _ACT_SIZE or end + 2 > n:
            break
        if mcrf4xx(data[i + 1 : end] + _ACT_EXTRA) != data[end] | (data[end + 1] << 8):
            break
        payload = data[i + 10 : end]
        if plen < _ACT_SIZE:
            payload += bytes(_ACT_SIZE - plen)
        out.append(ActuatorMessage(_ACT_UNPACK(payload), data[i + 5], data[i + 6]))
        i = end + 2
    return out, i
