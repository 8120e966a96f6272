"""MAVLink 2 framing at C speed (struct packing + X.25 checksum, no message objects) for both sides' hot paths.

``FrameParser`` splits received bytes into checked frames and decodes only those a caller wants (tiltlink's
link); ``FramePacker`` packs one message type from its payload values (the bridge's set points, the SITL's
HIL_SENSOR / HIL_STATE_QUATERNION); ``split_actuator_frames`` reads the leading run of HIL_ACTUATOR_CONTROLS
frames (the one message the SITL's simulator receives every step) and leaves the rest to pymavlink's parser.
pymavlink (set up in ``tiltlink.wire.mavlink``) is the reference: every layout and CRC_EXTRA comes from its
message classes, and the bytes equal its ``MAVLink.send`` (tested).
"""

from __future__ import annotations

from typing import Any

from tiltlink.wire.mavlink import mavlink, mcrf4xx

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
        unfinished tail in ``self.buf``, so no frame is copied before its checksum is checked.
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

    Replaces building a pymavlink message and ``MAVLink.send`` (generic ``_pack``: header object, bytearray,
    Python CRC accumulate) on both sides' hot paths. Wire order is pymavlink's ``ordered_fieldnames`` (fields
    sorted by size) with arrays flattened, e.g. HIL_ACTUATOR_CONTROLS: (time_usec, flags, controls[0..15], mode).
    Trailing zero bytes of the payload are truncated (at least one kept) as MAVLink 2 requires; the result equals
    pymavlink's ``MAVLink.send`` byte for byte (tested for every message packed this way).
    """

    __slots__ = ("_extra", "_id", "_pack", "msg_id")

    def __init__(self, msg_id: int) -> None:
        cls = mavlink.mavlink_map[msg_id]
        self.msg_id = msg_id
        self._pack = cls.unpacker.pack
        self._extra = bytes((cls.crc_extra,))
        self._id = msg_id.to_bytes(3, "little")

    def pack(self, values: tuple, seq: int, src_system: int, src_component: int, incompat: int = 0) -> bytes:
        """The frame, without a signature block; ``incompat`` 0x01 (signed) sets the flag so that
        ``tiltlink.wire.signing.Signing.sign`` can append the signature to it."""
        payload = self._pack(*values).rstrip(b"\x00") or b"\x00"
        body = bytes((len(payload), incompat, 0, seq, src_system, src_component)) + self._id + payload
        crc = mcrf4xx(body + self._extra)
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
        t = parser._types.get(msg_id) or parser._type(msg_id)  # ``FrameParser.unpack`` written out (hot path)
        self.name = t[8]  # type: ignore[index]
        unpacker, size = t[1], t[2]  # type: ignore[index]
        hdr = 10 if frame[0] == _V2 else 6
        plen = frame[1]
        if plen >= size:
            self.values = unpacker.unpack_from(frame, hdr)
        else:
            self.values = unpacker.unpack(frame[hdr : hdr + plen] + bytes(size - plen))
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


class ActuatorMessage:
    """A HIL_ACTUATOR_CONTROLS read by ``split_actuator_frames``: what the SITL's simulator asks of a pymavlink
    message."""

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


__all__ = ["ActuatorMessage", "FramePacker", "FrameParser", "RawMessage", "split_actuator_frames"]
