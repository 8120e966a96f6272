"""The one place where tiltlink makes pymavlink's process-global choices: MAVLink 2, dialect ``common``.

Every tiltlink module imports ``mavutil`` and ``mavlink`` from here, never from ``pymavlink`` directly, so the
environment variable is always set before pymavlink's first import.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # must be set before pymavlink.mavutil is first imported

from typing import Any

# MAVLink's X.25 checksum (CRC-16/MCRF4XX) in C, ``mcrf4xx(data, initial=0xFFFF) -> int``: the same function
# pymavlink itself uses whenever fastcrc is importable (a declared dependency), so packing, parsing and
# pymavlink all run one CRC code in every environment. Equal to pymavlink's pure-Python x25crc (tested).
from fastcrc.crc16 import mcrf4xx
from pymavlink import mavutil

mavutil.set_dialect("common")
mavlink = mavutil.mavlink

#: PX4 custom_mode value of OFFBOARD (main mode 6 in bits 16-23, sub mode 0).
PX4_CUSTOM_MODE_OFFBOARD = 6 << 16
#: PX4 main mode number of OFFBOARD, as DO_SET_MODE param2.
PX4_MAIN_MODE_OFFBOARD = 6


def px4_main_mode(custom_mode: int) -> int:
    """PX4 main mode (1 MANUAL ... 6 OFFBOARD) from a HEARTBEAT custom_mode."""
    return (int(custom_mode) >> 16) & 0xFF


def new_parser(src_system: int = 255, src_component: int = 190) -> mavlink.MAVLink:
    """A MAVLink 2 encoder/decoder that writes nowhere (use ``pack`` and send the bytes yourself) [-]."""
    mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.robust_parsing = True
    return mav


_FIELD_TYPES: dict[type, dict[str, str]] = {}


def field_types(msg: Any) -> dict[str, str]:
    """A pymavlink message's declared field types by name, as the MAVLink XML writes them (``"float"``,
    ``"uint8_t[4]"``, ``"char[50]"``), from its class's field list; one dict per message class (cached)."""
    cls = type(msg)
    types = _FIELD_TYPES.get(cls)
    if types is None:
        # fieldtypes follow fieldnames (the XML order), array_lengths the wire order (ordered_fieldnames)
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        types = {
            name: f"{t}[{lengths[name]}]" if lengths.get(name) else t
            for name, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)
        }
        _FIELD_TYPES[cls] = types
    return types


_V1, _V2 = 0xFE, 0xFD


class FrameParser:
    """Split received bytes into MAVLink 1/2 frames, checking length and checksum, without decoding them.

    ``feed(data)`` returns ``(frame, msg_id, src_system, src_component)`` per valid frame; ``decode(frame,
    msg_id)`` turns one into the pymavlink message (the same object ``MAVLink.parse_buffer`` would build, with
    ``get_msgbuf()`` the exact bytes). Splitting first lets the caller drop frames from other systems, or that
    it does not need, before paying for a decode. Counts: ``bad`` (bytes skipped while resynchronizing or with
    a wrong checksum or unknown incompatibility flags), ``unknown`` (frames of ids not in the dialect).
    """

    __slots__ = ("_types", "bad", "buf", "unknown")

    def __init__(self) -> None:
        self.buf = bytearray()
        self.bad = 0
        self.unknown = 0
        self._types: dict[int, tuple] = {}

    def _type(self, msg_id: int) -> tuple | None:
        t = self._types.get(msg_id)
        if t is None:
            cls = mavlink.mavlink_map.get(msg_id)
            if cls is None:
                return None
            simple = sum(cls.lengths) == len(cls.lengths)
            t = (cls, cls.unpacker, cls.unpacker.size, cls.crc_extra, simple, cls.orders, cls.lengths,
                 bytes((cls.crc_extra,)), cls.msgname)  # fmt: skip
            self._types[msg_id] = t
        return t

    def feed(self, data: bytes, keep_tail: bool = True) -> list[tuple[bytes, int, int, int]]:
        """Split ``data`` (after what an earlier call left unfinished) into checked frames.

        ``keep_tail`` (a byte stream: TCP, serial): an unfinished frame at the end waits for the next call.
        Without it (one UDP datagram, parsed on its own): a frame start whose frame does not fit in the rest of the
        datagram is a stray byte (skipped and counted in ``bad``, the search goes on after it), and nothing is
        carried into the next datagram.

        Works on one immutable ``bytes`` (the usual case: nothing left over, ``data`` itself) and keeps only the
        unfinished tail in ``self.buf``; it appended to and trimmed a bytearray and copied each frame's header
        and payload twice for the checksum.
        """
        own = self.buf
        if own:
            own += data
            buf = bytes(own)
        else:
            buf = bytes(data)
        out: list[tuple[bytes, int, int, int]] = []
        i, n = 0, len(buf)
        crc = mcrf4xx
        types = self._types
        while i < n:
            b = buf[i]
            if b != _V2 and b != _V1:
                j2, j1 = buf.find(b"\xfd", i), buf.find(b"\xfe", i)
                j = min(x for x in (j2, j1, n) if x >= 0)
                self.bad += j - i
                i = j
                continue
            if b == _V2:
                if n - i < 10:
                    if not keep_tail:
                        self.bad += 1
                        i += 1
                        continue
                    break
                plen, hdr = buf[i + 1], 10
                total = hdr + plen + 2 + (13 if buf[i + 2] & 1 else 0)
                msg_id = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
                sysid, compid = buf[i + 5], buf[i + 6]
            else:
                if n - i < 6:
                    if not keep_tail:
                        self.bad += 1
                        i += 1
                        continue
                    break
                plen, hdr = buf[i + 1], 6
                total = hdr + plen + 2
                msg_id, sysid, compid = buf[i + 5], buf[i + 3], buf[i + 4]
            if n - i < total:
                if not keep_tail:
                    self.bad += 1
                    i += 1
                    continue
                break
            # like pymavlink and the C library, a frame that fails is consumed whole
            t = types.get(msg_id) or self._type(msg_id)
            if t is None:
                self.unknown += 1
                i += total
                continue
            end = i + hdr + plen
            want = buf[end] | (buf[end + 1] << 8)
            if (b == _V2 and buf[i + 2] & 0xFE) or crc(buf[i + 1 : end] + t[7]) != want:
                self.bad += total
                i += total
                continue
            out.append((buf[i : i + total], msg_id, sysid, compid))
            i += total
        if i < n:
            own[:] = buf[i:]
        else:
            own.clear()
        return out

    def name(self, msg_id: int) -> str:
        return self._type(msg_id)[8]  # type: ignore[index]

    def unpack(self, frame: bytes, msg_id: int) -> tuple:
        """The payload of one frame as a tuple in wire order (fields sorted by size, arrays flattened).

        A full-length payload is unpacked in place (``unpack_from``), without slicing it out of the frame.
        """
        t = self._types.get(msg_id) or self._type(msg_id)
        unpacker, size = t[1], t[2]  # type: ignore[index]
        hdr = 10 if frame[0] == _V2 else 6
        plen = frame[1]
        if plen >= size:
            return unpacker.unpack_from(frame, hdr)
        return unpacker.unpack(frame[hdr : hdr + plen] + bytes(size - plen))

    def decode(self, frame: bytes, msg_id: int) -> Any:
        """The pymavlink message of one frame returned by ``feed``."""
        cls, unpacker, size, _extra, simple, orders, lengths = self._type(msg_id)[:7]  # type: ignore[index]
        v2 = frame[0] == _V2
        hdr = 10 if v2 else 6
        plen = frame[1]
        payload = frame[hdr : hdr + plen]
        if plen < size:
            payload = payload + bytes(size - plen)
        t = unpacker.unpack(payload[:size])
        if simple:
            args = [t[o] for o in orders]
        else:
            args = []
            for o in orders:
                ln = lengths[o]
                tip = sum(lengths[:o])
                f = t[tip]
                args.append(f if ln == 1 or isinstance(f, bytes) else list(t[tip : tip + ln]))
        for k, a in enumerate(args):
            if isinstance(a, bytes):
                args[k] = a.rstrip(b"\x00")
        m = cls(*args)
        m._signed = False
        m._msgbuf = bytearray(frame)
        m._payload = payload
        m._crc = frame[hdr + plen] | (frame[hdr + plen + 1] << 8)
        if v2:
            m._header = mavlink.MAVLink_header(msg_id, frame[2], frame[3], plen, frame[4], frame[5], frame[6])
        else:
            m._header = mavlink.MAVLink_header(msg_id, 0, 0, plen, frame[2], frame[3], frame[4])
        return m


class FramePacker:
    """Pack one message type into a MAVLink 2 frame from its payload values in wire order, at C speed.

    Wire order is pymavlink's ``ordered_fieldnames`` (fields sorted by size) with arrays flattened, e.g.
    HIL_ACTUATOR_CONTROLS: (time_usec, flags, controls[0..15], mode). Trailing zero bytes of the payload are
    truncated as MAVLink 2 requires; the result equals pymavlink's ``pack`` byte for byte (tested).
    """

    __slots__ = ("_crc_extra", "_id_bytes", "_struct", "msg_id")

    def __init__(self, msg_id: int) -> None:
        cls = mavlink.mavlink_map[msg_id]
        self.msg_id = msg_id
        self._struct = cls.unpacker
        self._crc_extra = bytes((cls.crc_extra,))
        self._id_bytes = bytes((msg_id & 0xFF, (msg_id >> 8) & 0xFF, msg_id >> 16))

    def pack(self, values: tuple, seq: int, src_system: int, src_component: int, incompat: int = 0) -> bytes:
        """The frame, without a signature block; ``incompat`` 0x01 (signed) sets the flag so that
        ``Signing.sign`` can append the signature to it."""
        payload = self._struct.pack(*values).rstrip(b"\x00") or b"\x00"
        head = bytes((len(payload), incompat, 0, seq, src_system, src_component)) + self._id_bytes
        body = head + payload
        crc = mcrf4xx(body + self._crc_extra)
        return b"\xfd" + body + bytes((crc & 0xFF, crc >> 8))


class RawMessage:
    """A frame split by ``FrameParser`` and only unpacked: ``values`` is the payload in wire order.

    Quacks like a pymavlink message for what the bridge's hot path asks (type, id, source); ``decoded()``
    builds the full pymavlink message on demand (for recording, or anything else).
    """

    __slots__ = ("_msg", "frame", "msg_id", "name", "parser", "src_component", "src_system", "values")

    def __init__(self, parser: FrameParser, frame: bytes, msg_id: int, sysid: int, compid: int) -> None:
        self.parser = parser
        self.frame = frame
        self.msg_id = msg_id
        self.src_system = sysid
        self.src_component = compid
        self.name = parser.name(msg_id)
        self.values = parser.unpack(frame, msg_id)
        self._msg: Any = None

    def get_type(self) -> str:
        return self.name

    def get_msgId(self) -> int:
        return self.msg_id

    def get_srcSystem(self) -> int:
        return self.src_system

    def get_srcComponent(self) -> int:
        return self.src_component

    def get_msgbuf(self) -> bytes:
        return self.frame

    def decoded(self) -> Any:
        if self._msg is None:
            self._msg = self.parser.decode(self.frame, self.msg_id)
        return self._msg


__all__ = [
    "PX4_CUSTOM_MODE_OFFBOARD",
    "PX4_MAIN_MODE_OFFBOARD",
    "FramePacker",
    "FrameParser",
    "RawMessage",
    "mavlink",
    "mavutil",
    "mcrf4xx",
    "new_parser",
    "px4_main_mode",
]
