"""Micro XRCE-DDS's serial framing (its "stream framing protocol"), the framing PX4's ``uxrce_dds_client`` uses
on a UART (``UXRCE_DDS_CFG`` = a serial port): one XRCE message per frame, HDLC-like.

A frame on the wire::

    0x7E | src | dst | len lo | len hi | payload (len bytes) | crc lo | crc hi
           `-------------- escaped: 0x7E and 0x7D become 0x7D, byte ^ 0x20 -----'

``src``/``dst`` are one-byte addresses (PX4's client is 1, its agent 0); the CRC covers the payload only and is
CRC-16/ARC (polynomial 0x8005 reflected, initial value 0, no final XOR: check value 0xBB3D for b"123456789"),
the table eProsima's client builds in. Every byte after the begin flag is escaped, CRC included. A receiver
drops frames for another address, frames longer than its buffer (PX4: 512 bytes, the client's serial MTU) and
frames whose CRC does not match; an unescaped 0x7E inside a frame (or an escaped one) starts a new frame.

``encode_frame`` builds a frame, ``FrameDecoder.feed`` takes bytes as they arrive (any split, any garbage
between frames) and returns the complete frames. The decoder works on whole runs between flags with
``bytes.find``/``replace`` instead of a byte-by-byte state machine: Python pays per operation, and a 100-byte
frame is then about ten operations plus the CRC loop, rather than a few hundred.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "AGENT_ADDRESS",
    "BEGIN_FLAG",
    "CLIENT_ADDRESS",
    "ESC_FLAG",
    "FRAME_OVERHEAD",
    "MTU",
    "XOR_FLAG",
    "Frame",
    "FrameDecoder",
    "crc16",
    "encode_frame",
]

BEGIN_FLAG, ESC_FLAG, XOR_FLAG = 0x7E, 0x7D, 0x20
AGENT_ADDRESS, CLIENT_ADDRESS = 0, 1
"""The addresses PX4's client frames with (remote 0 = the agent, local 1 = itself)."""
MTU = 512
"""[bytes] the largest payload eProsima's client sends or takes over serial (UXR_CONFIG_SERIAL_TRANSPORT_MTU)."""
FRAME_OVERHEAD = 7
"""[bytes] flag + 4 header + 2 CRC, before escaping (an escape adds 1 byte per 0x7E or 0x7D, about 0.8 %)."""
_HEADER = 4


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16/ARC of ``data`` (continuing from ``crc``): the frame's checksum."""
    table = _TABLE
    for b in data:
        crc = (crc >> 8) ^ table[(crc ^ b) & 0xFF]
    return crc


def _escape(data: bytes) -> bytes:
    return data.replace(b"\x7d", b"\x7d\x5d").replace(b"\x7e", b"\x7d\x5e")


def _unescape(run: bytes) -> bytes | None:
    """The bytes ``run`` (no flag inside) stands for; None when it ends in a lone escape (the next byte is due)."""
    if ESC_FLAG not in run:
        return run
    if run.endswith(b"\x7d") and (len(run) - len(run.rstrip(b"\x7d"))) % 2 == 1:
        return None
    if run.count(b"\x7d") == run.count(b"\x7d\x5e") + run.count(b"\x7d\x5d"):  # what eProsima's encoder writes
        return run.replace(b"\x7d\x5e", b"\x7e").replace(b"\x7d\x5d", b"\x7d")
    out = bytearray()  # any other escaped byte: decoded as its receiver does (XOR 0x20)
    it = iter(run)
    for b in it:
        out.append(next(it) ^ XOR_FLAG if b == ESC_FLAG else b)
    return bytes(out)


def encode_frame(payload: bytes, source: int, destination: int) -> bytes:
    """One frame carrying ``payload`` (one XRCE message) from address ``source`` to ``destination``."""
    n = len(payload)
    if n > 0xFFFF:
        raise ValueError(f"a serial frame carries at most 65535 bytes, not {n}")
    crc = crc16(payload)
    body = bytes((source & 0xFF, destination & 0xFF, n & 0xFF, n >> 8)) + payload + bytes((crc & 0xFF, crc >> 8))
    return b"\x7e" + _escape(body)


@dataclass(frozen=True)
class Frame:
    """A frame that arrived intact: ``payload`` is one XRCE message."""

    source: int
    destination: int
    payload: bytes


class FrameDecoder:
    """Frames out of a byte stream, for the receiver at ``address`` (frames to others are dropped and counted).

    ``feed(data)`` returns the frames completed by ``data``; a frame split across calls waits in the buffer.
    Counters: ``garbage`` (bytes outside any frame), ``bad_crc``, ``truncated`` (a new flag before the frame's
    end), ``too_long`` (longer than ``max_payload``), ``other_address``.
    """

    def __init__(self, address: int, max_payload: int = MTU) -> None:
        self.address = address
        self.max_payload = max_payload
        self.buf = bytearray()
        self.frames = 0
        self.garbage = 0
        self.bad_crc = 0
        self.truncated = 0
        self.too_long = 0
        self.other_address = 0

    @property
    def dropped(self) -> int:
        """Frames that began but were not delivered."""
        return self.bad_crc + self.truncated + self.too_long + self.other_address

    def feed(self, data: bytes) -> list[Frame]:
        buf = self.buf
        buf += data
        out: list[Frame] = []
        while buf:
            start = buf.find(BEGIN_FLAG)
            if start < 0:
                self.garbage += len(buf)
                buf.clear()
                break
            if start:
                self.garbage += start
                del buf[:start]
            end = buf.find(BEGIN_FLAG, 1)  # the next flag bounds this frame
            stop = len(buf) if end < 0 else end
            body = _unescape(bytes(buf[1:stop]))
            if body is not None and len(body) >= _HEADER:
                n = body[2] | (body[3] << 8)
                if n > self.max_payload:
                    self.too_long += 1
                    del buf[:1]
                    continue
                if len(body) >= _HEADER + n + 2:
                    del buf[:stop]
                    self.garbage += len(body) - (_HEADER + n + 2)
                    self._deliver(body, n, out)
                    continue
            if end < 0:
                if len(buf) > 2 * (self.max_payload + FRAME_OVERHEAD):  # cannot be one frame any more
                    self.truncated += 1
                    del buf[:1]
                    continue
                break  # the rest of the frame is still on its way
            self.truncated += 1  # a new frame began before this one's end
            del buf[:end]
        return out

    def _deliver(self, body: bytes, n: int, out: list[Frame]) -> None:
        payload = body[_HEADER : _HEADER + n]
        crc = body[_HEADER + n] | (body[_HEADER + n + 1] << 8)
        if crc16(payload) != crc:
            self.bad_crc += 1
        elif body[1] != self.address:
            self.other_address += 1
        else:
            self.frames += 1
            out.append(Frame(body[0], body[1], payload))
