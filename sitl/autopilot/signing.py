"""MAVLink 2 message signing for the SITL's autopilot role (``--signing-key FILE``), as the MAVLink spec
(https://mavlink.io/en/guide/message_signing.html) and ArduPilot do it; PX4 v1.14, which the SITL imitates,
has none, so without a key nothing changes.

Key file: 64 hexadecimal digits are the 32-byte key; any other text is a passphrase hashed with SHA-256 (as
MAVProxy's ``signing setup PASSPHRASE`` does); surrounding whitespace is ignored.

Receiving (``check``): only MAVLink 2 frames with flag 0x01, a signature equal to the first 48 bits of
SHA-256(key + frame up to and including the timestamp), a timestamp [10 µs since 2015-01-01 UTC] above the last
accepted from the same (link id, system, component) stream, and, for a stream's first frame, at most one minute
behind the local timestamp. A stream's timestamp moves only after its signature matched (pymavlink moves it
before, so one forged far-future timestamp locks the real sender out). Sending (``sign_packed``): the flag set,
the CRC recomputed, a timestamp one above the last sent and never behind the wall clock.

The same rules as tiltlink's ``tiltlink/link/mavlink/signing.py``; the SITL imports nothing from tiltlink, and a
test holds the two to the same bytes.
"""

from __future__ import annotations

import hashlib
import re
import time

from fastcrc.crc16 import mcrf4xx

from tiltlink.wire.mavlink import mavlink

EPOCH_OFFSET_S = 1420070400  # 2015-01-01 00:00:00 UTC in Unix seconds
MAX_BEHIND = 6_000_000  # one minute in 10 µs units
IFLAG_SIGNED = 0x01
_HEX64 = re.compile(r"[0-9a-fA-F]{64}")


class KeyFileError(ValueError):
    """A key file that cannot be used; the message is one line naming the file."""


def load_key(path: str) -> bytes:
    """The 32-byte key in ``path`` (module doc); KeyFileError otherwise."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise KeyFileError(f"--signing-key {path}: cannot read it ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8").strip()
    except UnicodeDecodeError:
        text = "\x00"
    if "\x00" in text:
        raise KeyFileError(f"--signing-key {path}: not text; write 64 hex digits or a passphrase on one line")
    if not text:
        raise KeyFileError(f"--signing-key {path}: it is empty; write 64 hex digits or a passphrase")
    if _HEX64.fullmatch(text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


def wall_timestamp() -> int:
    """Now as a signing timestamp [10 µs since 2015-01-01 UTC]."""
    return max(0, int((time.time() - EPOCH_OFFSET_S) * 100_000))


class Signing:
    """The autopilot link's signing state and its counts (``rejected`` by reason, ``accepted``)."""

    def __init__(self, key: bytes, link_id: int = 0) -> None:
        if len(key) != 32:
            raise ValueError("a MAVLink signing key is 32 bytes")
        self._keyed = hashlib.sha256(key)
        self.link_id = link_id & 0xFF
        self.timestamp = wall_timestamp()
        self.streams: dict[tuple[int, int, int], int] = {}
        self.rejected: dict[str, int] = {}
        self.accepted = 0

    def sign_packed(self, frame: bytes) -> bytes:
        """An unsigned MAVLink 2 frame (pymavlink's pack) as a signed one; other bytes unchanged."""
        if len(frame) < 12 or frame[0] != 0xFD or frame[2] & IFLAG_SIGNED:
            return frame
        cls = mavlink.mavlink_map.get(frame[7] | (frame[8] << 8) | (frame[9] << 16))
        if cls is None:
            return frame
        body = bytearray(frame[: 10 + frame[1]])
        body[2] |= IFLAG_SIGNED
        crc = mcrf4xx(bytes(body[1:]) + bytes((cls.crc_extra,)))
        body += bytes((crc & 0xFF, crc >> 8))
        ts = min(max(self.timestamp + 1, wall_timestamp()), (1 << 48) - 1)  # 48 bits: stay at the top
        self.timestamp = ts
        body += bytes((self.link_id,)) + ts.to_bytes(6, "little")
        h = self._keyed.copy()
        h.update(body)
        return bytes(body) + h.digest()[:6]

    def check(self, frame: bytes, sysid: int, compid: int) -> str | None:
        """None if the frame is accepted, else why not (counted in ``rejected``)."""
        reason = self._verdict(frame, sysid, compid)
        if reason is None:
            self.accepted += 1
        else:
            self.rejected[reason] = self.rejected.get(reason, 0) + 1
        return reason

    def _verdict(self, frame: bytes, sysid: int, compid: int) -> str | None:
        if frame[0] != 0xFD:
            return "mavlink1"
        if not frame[2] & IFLAG_SIGNED or len(frame) < 25:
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
            return "too old"
        self.streams[key] = ts
        self.timestamp = max(self.timestamp, ts)
        return None


__all__ = ["KeyFileError", "Signing", "load_key", "wall_timestamp"]
