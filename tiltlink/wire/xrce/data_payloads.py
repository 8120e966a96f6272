"""Typed payloads of the data and reliability submessages: READ_DATA, WRITE_DATA, DATA (format DATA: the sample's
body follows the request and object ids, nothing else), ACKNACK, HEARTBEAT and FRAGMENT.

PX4 publishes one WRITE_DATA per sample (``request id | datawriter id | body``); the agent's samples for one of
PX4's readers are DATA carrying the request id of that reader's READ_DATA. The body is the sample's CDR without
an encapsulation header (its layout is PX4's message, see ``tiltlink.wire.uorb``).
"""

from __future__ import annotations

from dataclasses import dataclass

from tiltlink.wire.xrce.cursor import Reader, Writer
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.objects import ObjectId
from tiltlink.wire.xrce.session_payloads import read_request, write_request

FORMAT_DATA = 0x00
FORMAT_SAMPLE = 0x02
FORMAT_DATA_SEQ = 0x08
FORMAT_SAMPLE_SEQ = 0x0A
FORMAT_PACKED_SAMPLES = 0x0E
FORMAT_MASK = 0x0E  # the data format lives in flag bits 1..3 of WRITE_DATA / DATA
FLAG_LAST_FRAGMENT = 0x02
UNLIMITED_SAMPLES = 0xFFFF


@dataclass(frozen=True, slots=True)
class DeliveryControl:
    max_samples: int = UNLIMITED_SAMPLES
    max_elapsed_time: int = 0
    max_bytes_per_second: int = 0
    min_pace_period: int = 0


@dataclass(frozen=True, slots=True)
class ReadData:
    """PX4 sends one after each DATAREADER it creates: preferred stream 0x01 (the replier's: 0x80)."""

    request_id: int
    object_id: ObjectId
    preferred_stream: int
    data_format: int = FORMAT_DATA
    content_filter: str | None = None
    delivery_control: DeliveryControl | None = None

    @classmethod
    def decode(cls, r: Reader) -> ReadData:
        request_id, object_id = read_request(r)
        stream, fmt = r.u8("preferred stream"), r.u8("data format")
        content_filter = r.optional_string("content filter")
        control = None
        if r.boolean("delivery control present"):
            control = DeliveryControl(r.u16("max samples"), r.u16("max elapsed time"), r.u16("max bytes/s"),
                                      r.u16("min pace period"))  # fmt: skip
        return cls(request_id, object_id, stream, fmt, content_filter, control)

    def encode(self, w: Writer) -> None:
        write_request(w, self.request_id, self.object_id)
        w.u8(self.preferred_stream)
        w.u8(self.data_format)
        w.optional_string(self.content_filter)
        w.boolean(self.delivery_control is not None)
        if self.delivery_control is not None:
            c = self.delivery_control
            for value in (c.max_samples, c.max_elapsed_time, c.max_bytes_per_second, c.min_pace_period):
                w.u16(value)


def _read_sample(r: Reader) -> tuple[int, ObjectId, bytes]:
    request_id, object_id = read_request(r)
    return request_id, object_id, r.take(r.remaining, "body")


@dataclass(frozen=True, slots=True)
class WriteData:
    """A sample from PX4's data writer (or a replier's reply). ``data_format``: flag bits; the body is kept raw."""

    request_id: int
    object_id: ObjectId
    body: bytes
    data_format: int = FORMAT_DATA

    @classmethod
    def decode(cls, r: Reader, flags: int) -> WriteData:
        return cls(*_read_sample(r), flags & FORMAT_MASK)

    def encode(self, w: Writer) -> None:
        write_request(w, self.request_id, self.object_id)
        w.raw(self.body)


@dataclass(frozen=True, slots=True)
class Data:
    """A sample for one of PX4's readers; ``request_id`` is that reader's READ_DATA request id."""

    request_id: int
    object_id: ObjectId
    body: bytes
    data_format: int = FORMAT_DATA

    @classmethod
    def decode(cls, r: Reader, flags: int) -> Data:
        return cls(*_read_sample(r), flags & FORMAT_MASK)

    def encode(self, w: Writer) -> None:
        write_request(w, self.request_id, self.object_id)
        w.raw(self.body)


def _check_u16(what: str, value: int) -> None:
    if not 0 <= value <= 0xFFFF:
        raise XrceError(f"{what} {value} is not 16 bits")


@dataclass(frozen=True, slots=True)
class AckNack:
    """The receiver's state of a reliable ``stream_id``: everything before ``first_unacked`` arrived; bit i of
    ``nack_bitmap`` asks again for ``first_unacked + i``. The 2-byte bitmap is read as ``(b0 << 8) | b1``."""

    first_unacked: int
    nack_bitmap: int
    stream_id: int

    def __post_init__(self) -> None:
        _check_u16("first unacked", self.first_unacked)
        _check_u16("nack bitmap", self.nack_bitmap)

    @classmethod
    def decode(cls, r: Reader) -> AckNack:
        first = r.u16("first unacked")
        bitmap = r.take(2, "nack bitmap")
        return cls(first, (bitmap[0] << 8) | bitmap[1], r.u8("stream id"))

    def encode(self, w: Writer) -> None:
        w.u16(self.first_unacked)
        w.raw(bytes((self.nack_bitmap >> 8, self.nack_bitmap & 0xFF)))
        w.u8(self.stream_id)


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """The sender's state of a reliable ``stream_id``: messages ``first_unacked..last_unacked`` are unacknowledged
    (sent about 100-200 ms after a gap, never without loss)."""

    first_unacked: int
    last_unacked: int
    stream_id: int

    def __post_init__(self) -> None:
        _check_u16("first unacked", self.first_unacked)
        _check_u16("last unacked", self.last_unacked)

    @classmethod
    def decode(cls, r: Reader) -> Heartbeat:
        return cls(r.u16("first unacked"), r.u16("last unacked"), r.u8("stream id"))

    def encode(self, w: Writer) -> None:
        w.u16(self.first_unacked)
        w.u16(self.last_unacked)
        w.u8(self.stream_id)


@dataclass(frozen=True, slots=True)
class Fragment:
    """One piece of submessages too long for one message, in consecutive messages of a reliable stream; ``last``
    (flag 0x02) marks the final piece. The pieces joined are submessages again (see ``fragments``)."""

    data: bytes
    last: bool = False

    @property
    def flags(self) -> int:
        return FLAG_LAST_FRAGMENT if self.last else 0

    @classmethod
    def decode(cls, r: Reader, flags: int) -> Fragment:
        return cls(r.take(r.remaining, "fragment"), bool(flags & FLAG_LAST_FRAGMENT))

    def encode(self, w: Writer) -> None:
        w.raw(self.data)
