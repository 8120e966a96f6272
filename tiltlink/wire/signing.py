"""MAVLink 2 message signing (https://mavlink.io/en/guide/message_signing.html): the key file's text, signing
outgoing frames, checking incoming ones. Pure: the wall clock comes in as a timestamp, a key file as its bytes.

A signed frame has incompatibility flag 0x01 and 13 more bytes after the CRC: link id (1), timestamp (6, little
endian, 10 µs units since 2015-01-01 00:00 UTC) and signature (6): the first 48 bits of
SHA-256(secret key + header + payload + CRC + link id + timestamp).

With a key, ``Signing.check`` accepts a frame only if it is MAVLink 2, signed, its signature matches and its
timestamp is newer than the last one accepted from the same (link id, system, component) stream, or, for the first
frame of a stream, not more than one minute (6 000 000 units) behind the local timestamp (as the spec and its C
library do: a sender whose timestamp counts frames, like pymavlink's, falls behind the wall clock and must not be
cut off later). Everything else is counted by reason in ``rejected`` and dropped. The local timestamp starts at
the wall clock and is the largest of the last one sent and the newest accepted; each outgoing frame gets one more
than the last, and never less than the wall clock.

Deliberately unlike pymavlink's ``check_signature``: a stream's timestamp is updated only after the signature
matched, so a forged frame with a far-future timestamp cannot lock the real sender out. No unsigned message is
accepted (PX4 v1.18 lets HEARTBEAT, RADIO_STATUS, ADSB_VEHICLE and COLLISION in unsigned; a forged HEARTBEAT is
exactly what the bridge must not believe). Used by tiltlink's MAVLink link and by the SITL's autopilot role.
"""

from __future__ import annotations

import hashlib
import re
import struct

from tiltlink.wire.mavlink import mavlink, mcrf4xx

#: seconds from the Unix epoch to the MAVLink signing epoch (2015-01-01 00:00:00 UTC)
EPOCH_OFFSET_S = 1420070400
#: 10 µs units in one minute: how far behind the local timestamp a timestamp may be
MAX_BEHIND = 6_000_000
SIGNATURE_LEN = 13
MAX_TIMESTAMP = (1 << 48) - 1
IFLAG_SIGNED = 0x01
#: reasons a frame is rejected, the keys of ``Signing.rejected``
REASONS = ("mavlink1", "unsigned", "bad signature", "replayed", "too old")

_HEX64 = re.compile(r"[0-9a-fA-F]{64}")
_BLOCK = struct.Struct("<BQ")  # link id + timestamp; the first 7 bytes are the block's (48-bit timestamp)


class SigningKeyError(ValueError):
    """The key file cannot be used (missing, empty, not text); the message names the file."""


def key_from_text(text: str) -> bytes:
    """The 32-byte secret key from a key file's text [-].

    64 hexadecimal digits are the key itself; any other text is a passphrase, hashed with SHA-256 as MAVProxy's
    ``signing setup PASSPHRASE`` / ``signing key PASSPHRASE`` and Mission Planner do, so the same passphrase gives
    the same key there and here. Surrounding whitespace (the file's final newline) is not part of it.
    """
    s = text.strip()
    if not s:
        raise ValueError("it is empty")
    if _HEX64.fullmatch(s):
        return bytes.fromhex(s)
    return hashlib.sha256(s.encode("utf-8")).digest()


def key_from_file(raw: bytes, path: str) -> bytes:
    """The secret key from the bytes of key file ``path`` (see ``key_from_text``); SigningKeyError with a one-line
    reason naming ``--signing-key PATH`` otherwise."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise SigningKeyError(
            f"--signing-key {path}: not text; write the key as 64 hex digits or a passphrase on one line"
        ) from None
    if "\x00" in text:
        raise SigningKeyError(f"--signing-key {path}: not text (NUL bytes); write 64 hex digits or a passphrase")
    try:
        return key_from_text(text)
    except ValueError as exc:
        raise SigningKeyError(f"--signing-key {path}: {exc}; write 64 hex digits or a passphrase") from None


def unreadable_key_file(path: str, exc: OSError) -> SigningKeyError:
    """The error for a key file that cannot be read (the caller reads it)."""
    return SigningKeyError(f"--signing-key {path}: cannot read it ({exc.strerror or exc})")


def wall_timestamp(now_s: float) -> int:
    """Unix time ``now_s`` [s] as a signing timestamp [10 µs since 2015-01-01 UTC]."""
    return max(0, int((now_s - EPOCH_OFFSET_S) * 100_000))


def _crc_extra(msg_id: int) -> int | None:
    cls = mavlink.mavlink_map.get(msg_id)
    return None if cls is None else int(cls.crc_extra)


def strip_signature(frame: bytes) -> bytes:
    """``frame`` without its signature block, flag cleared and CRC recomputed (what a log may keep, as the
    signing spec asks); other frames unchanged."""
    if len(frame) < 10 + 2 + SIGNATURE_LEN or frame[0] != 0xFD or not frame[2] & IFLAG_SIGNED:
        return frame
    extra = _crc_extra(frame[7] | (frame[8] << 8) | (frame[9] << 16))
    if extra is None:
        return frame
    body = bytearray(frame[: 10 + frame[1]])
    body[2] &= ~IFLAG_SIGNED & 0xFF
    crc = mcrf4xx(bytes(body[1:]) + bytes((extra,)))
    return bytes(body) + bytes((crc & 0xFF, crc >> 8))


class Signing:
    """One link's signing state: the key, our link id, the timestamps, and the counts of rejected frames.

    ``timestamp`` is the local timestamp to start from: the wall clock (``wall_timestamp(time.time())``).
    ``sign(frame, wall)`` appends a signature to a frame packed with the signed flag already set (``FramePacker``
    with ``incompat=IFLAG_SIGNED``); ``sign_packed(frame, wall)`` takes an unsigned MAVLink 2 frame (pymavlink's
    ``pack``), sets the flag, recomputes the CRC and signs; ``wall`` is the wall clock as a signing timestamp.
    ``check(frame, sysid, compid)`` is the receive rule (module doc).
    """

    __slots__ = ("_keyed", "accepted", "link_id", "rejected", "streams", "timestamp")

    def __init__(self, key: bytes, timestamp: int, link_id: int = 0) -> None:
        if len(key) != 32:
            raise ValueError(f"a MAVLink signing key is 32 bytes, got {len(key)}")
        self._keyed = hashlib.sha256(key)  # the key hashed once; copied per frame
        self.link_id = int(link_id) & 0xFF
        self.timestamp = int(timestamp)  # the local timestamp (last sent or newest accepted)
        self.streams: dict[tuple[int, int, int], int] = {}  # (link id, system, component) -> last timestamp
        self.rejected: dict[str, int] = dict.fromkeys(REASONS, 0)
        self.accepted = 0

    # -- sending -----------------------------------------------------------------------------------------
    def sign(self, frame: bytes, wall: int) -> bytes:
        """``frame`` (flag 0x01 set, CRC over it) with the 13-byte signature block appended."""
        ts = self.timestamp + 1
        if wall > ts:
            ts = wall
        if ts > MAX_TIMESTAMP:  # 48 bits (in the year 2104, or after a peer's far-future one): stay at the top
            ts = MAX_TIMESTAMP
        self.timestamp = ts
        signed = frame + _BLOCK.pack(self.link_id, ts)[:7]
        h = self._keyed.copy()
        h.update(signed)
        return signed + h.digest()[:6]

    def sign_packed(self, frame: bytes, wall: int) -> bytes:
        """An unsigned MAVLink 2 frame re-flagged as signed, its CRC recomputed, and signed."""
        if frame[0] != 0xFD:
            raise ValueError("only MAVLink 2 frames can be signed")
        extra = _crc_extra(frame[7] | (frame[8] << 8) | (frame[9] << 16))
        if extra is None:
            raise ValueError("cannot sign a frame of an unknown message id")
        body = bytearray(frame[: 10 + frame[1]])
        body[2] |= IFLAG_SIGNED
        crc = mcrf4xx(bytes(body[1:]) + bytes((extra,)))
        return self.sign(bytes(body) + bytes((crc & 0xFF, crc >> 8)), wall)

    # -- receiving ---------------------------------------------------------------------------------------
    def check(self, frame: bytes, sysid: int, compid: int) -> str | None:
        """None if ``frame`` (length and CRC already checked) is accepted, else the reason it is dropped (also
        counted in ``rejected``)."""
        reason = self._verdict(frame, sysid, compid)
        if reason is None:
            self.accepted += 1
        else:
            self.rejected[reason] += 1
        return reason

    def _verdict(self, frame: bytes, sysid: int, compid: int) -> str | None:
        if frame[0] != 0xFD:
            return "mavlink1"
        if not frame[2] & IFLAG_SIGNED or len(frame) < 12 + SIGNATURE_LEN:
            return "unsigned"
        h = self._keyed.copy()
        h.update(frame[:-6])
        if h.digest()[:6] != frame[-6:]:
            return "bad signature"
        ts = int.from_bytes(frame[-12:-6], "little")
        key = (frame[-13], sysid, compid)
        last = self.streams.get(key)
        if last is not None:
            if ts <= last:
                return "replayed"
        elif ts + MAX_BEHIND < self.timestamp:
            return "too old"  # a new stream more than a minute behind (a replay from an earlier session)
        self.streams[key] = ts
        if ts > self.timestamp:
            self.timestamp = ts
        return None

    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def summary(self) -> dict[str, int]:
        """The counts by reason that are not zero, plus ``accepted``."""
        out = {k: v for k, v in self.rejected.items() if v}
        out["accepted"] = self.accepted
        return out


__all__ = [
    "EPOCH_OFFSET_S",
    "IFLAG_SIGNED",
    "MAX_BEHIND",
    "MAX_TIMESTAMP",
    "REASONS",
    "SIGNATURE_LEN",
    "Signing",
    "SigningKeyError",
    "key_from_file",
    "key_from_text",
    "strip_signature",
    "unreadable_key_file",
    "wall_timestamp",
]
