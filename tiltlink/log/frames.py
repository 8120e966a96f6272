"""A link frame's log message, encoded: `FrameEncoder` turns `WireRecord`s into the JSON of their channel
(``/<protocol>/<direction>/<name>``, `tiltlink.log.wire_schema`), one frame (`FrameEncoder.encode`) or a link's
whole drain at once (`FrameEncoder.encode_events`, the bridge's path: one call per drain rather than one per
frame, 2-4 frames per 1 kHz cycle).

The message is ``{"t", "msgid", "name", "sysid", "compid", "raw" (base64), "fields"}``; what lies between ``t``
and ``raw`` is the same for every frame of a type and sender, so it is encoded once (an envelope, kept per type
and sender, at most `FRAME_HEADS` of them) and a frame costs two encoder calls (``t`` and ``fields``), a base64
and a join.
"""

from __future__ import annotations

from binascii import b2a_base64
from collections.abc import Callable, Sequence

from tiltlink.log.encode import Encode, encode_slow
from tiltlink.wire.record import WireEvent, WireRecord

#: at most this many frame envelopes (channel and encoded header per type and sender) are kept
FRAME_HEADS = 4096

#: (direction, protocol, name, msgid, sysid, compid)
FrameKey = tuple[str, str, str, int, int, int]


class FrameEncoder:
    """Encode link frames as log messages. ``channel(direction, record)``: the channel id of a frame's type,
    called at a type's first frame (it registers the channel; ValueError for an unknown direction or
    protocol). ``fast`` may raise ValueError/TypeError for a message it does not take; ``safe`` never raises."""

    __slots__ = ("_channel", "_fast", "_heads", "_safe")

    def __init__(self, channel: Callable[[str, WireRecord], int], fast: Encode, safe: Encode) -> None:
        self._channel = channel
        self._fast = fast
        self._safe = safe
        self._heads: dict[FrameKey, tuple[int, bytes]] = {}

    def _head(self, key: FrameKey, record: WireRecord) -> tuple[int, bytes]:
        """The channel of a frame's type and its envelope's JSON from ``msgid`` to the opening quote of
        ``raw``, kept for the next frames of this type and sender."""
        direction, _, name, msgid, sysid, compid = key
        cid = self._channel(direction, record)
        envelope = encode_slow({"msgid": msgid, "name": name, "sysid": sysid, "compid": compid})
        head = (cid, b"," + envelope[1:-1] + b',"raw":"')
        if len(self._heads) >= FRAME_HEADS:  # senders without end (a spoofer): start over
            self._heads.clear()
        self._heads[key] = head
        return head

    def _slow(self, t: float, record: WireRecord) -> bytes:
        """The message through one dict and the safe encoder (a field the fast one does not take)."""
        _, msgid, name, sysid, compid, raw, fields, _ = record
        msg = {"t": t, "msgid": msgid, "name": name, "sysid": sysid, "compid": compid}
        msg["raw"], msg["fields"] = b2a_base64(raw, newline=False).decode("ascii"), fields
        return self._safe(msg)

    def encode(self, direction: str, record: WireRecord, t: float) -> tuple[int, bytes]:
        """(channel id, message) of one frame ("in" or "out") whose ``t`` is ``t`` [s]."""
        protocol, msgid, name, sysid, compid, raw, fields, _ = record
        key = (direction, protocol, name, msgid, sysid, compid)
        head = self._heads.get(key)
        if head is None:
            head = self._head(key, record)
        cid, envelope = head
        encode = self._fast
        try:
            data = b"".join((b'{"t":', encode(t), envelope, b2a_base64(raw, newline=False), b'","fields":',
                             encode(fields), b"}"))  # fmt: skip
        except (ValueError, TypeError):  # bytes, numpy values, ...
            data = self._slow(t, record)
        return cid, data

    def encode_events(
        self, events: Sequence[WireEvent], log_shift_ns: int, flight_shift_ns: int, at_ns: int | None
    ) -> tuple[list[int], list[int], list[bytes]]:
        """(channel ids, log times [ns], messages) of a link's drained frames, in order. A frame seen at
        ``t_ns`` (the link's clock [ns]) is logged at ``t_ns + log_shift_ns`` with ``t`` the flight clock
        ``max(0, t_ns + flight_shift_ns)``; with ``at_ns`` every frame is logged at ``at_ns`` with ``t`` =
        ``at_ns`` (lockstep: the peer's clock has no counterpart on the link's)."""
        heads, encode, b64 = self._heads, self._fast, b2a_base64
        cids: list[int] = []
        times: list[int] = []
        datas: list[bytes] = []
        for direction, t_ns, record in events:
            protocol, msgid, name, sysid, compid, raw, fields, _ = record
            key = (direction, protocol, name, msgid, sysid, compid)
            head = heads.get(key)
            if head is None:
                head = self._head(key, record)
            if at_ns is None:
                t_log, t_flight = t_ns + log_shift_ns, t_ns + flight_shift_ns
                t = t_flight * 1e-9 if t_flight > 0 else 0.0
            else:
                t_log, t = at_ns, at_ns * 1e-9
            try:
                data = b"".join((b'{"t":', encode(t), head[1], b64(raw, newline=False), b'","fields":',
                                 encode(fields), b"}"))  # fmt: skip
            except (ValueError, TypeError):
                data = self._slow(t, record)
            cids.append(head[0])
            times.append(t_log)
            datas.append(data)
        return cids, times, datas


__all__ = ["FRAME_HEADS", "FrameEncoder"]
