"""Typed payloads of the session-control submessages: CREATE_CLIENT / STATUS_AGENT (connect), GET_INFO / INFO
(ping), DELETE / STATUS (entity and session replies), TIMESTAMP / TIMESTAMP_REPLY (time sync).

Each class has ``decode(Reader)`` and ``encode(Writer)``; ``codec`` pairs them with submessage ids and flags.
Request and object ids are 2-byte arrays (big endian in effect), everything else follows the endianness flag.
"""

from __future__ import annotations

from dataclasses import dataclass

from tiltlink.wire.xrce.cursor import Reader, Writer
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.objects import AGENT_OBJECT, ObjectId, ObjectKind

XRCE_COOKIE = b"XRCE"
XRCE_VERSION = b"\x01\x00"
VENDOR_EPROSIMA = b"\x01\x0f"  # what PX4's client (eProsima's) announces
INFO_CONFIGURATION = 0x01
INFO_ACTIVITY = 0x02

STATUS_OK = 0x00
STATUS_OK_MATCHED = 0x01
STATUS_ERR_DDS_ERROR = 0x80
STATUS_ERR_MISMATCH = 0x81
STATUS_ERR_ALREADY_EXISTS = 0x82
STATUS_ERR_DENIED = 0x83
STATUS_ERR_UNKNOWN_REFERENCE = 0x84
STATUS_ERR_INVALID_DATA = 0x85
STATUS_ERR_INCOMPATIBLE = 0x86
STATUS_ERR_RESOURCES = 0x87


def read_request(r: Reader) -> tuple[int, ObjectId]:
    """BaseObjectRequest: request id (2 bytes, big endian) and object id."""
    request_id = int.from_bytes(r.take(2, "request id"), "big")
    return request_id, ObjectId.from_bytes(r.take(2, "object id"))


def write_request(w: Writer, request_id: int, object_id: ObjectId) -> None:
    if not 0 <= request_id <= 0xFFFF:
        raise XrceError(f"request id {request_id} is not 16 bits")
    w.raw(request_id.to_bytes(2, "big"))
    w.raw(object_id.to_bytes())


def _write_fixed(w: Writer, what: str, value: bytes, size: int) -> None:
    if len(value) != size:
        raise XrceError(f"{what} must be {size} bytes, got {len(value)}")
    w.raw(value)


def _read_properties(r: Reader) -> tuple[tuple[str, str], ...]:
    if not r.boolean("properties present"):
        return ()
    count = r.u32("property count")
    if count > r.remaining:
        raise XrceError(f"property count {count} larger than the payload")
    return tuple((r.string("property name"), r.string("property value")) for _ in range(count))


def _write_properties(w: Writer, properties: tuple[tuple[str, str], ...]) -> None:
    w.boolean(bool(properties))
    if properties:
        w.u32(len(properties))
        for name, value in properties:
            w.string(name)
            w.string(value)


@dataclass(frozen=True, slots=True)
class CreateClient:
    """PX4 asks for a session: its key (``UXRCE_DDS_KEY``; SITL instance + 1), session id (0x81), MTU (508)."""

    client_key: bytes
    session_id: int
    mtu: int
    cookie: bytes = XRCE_COOKIE
    version: bytes = XRCE_VERSION
    vendor: bytes = VENDOR_EPROSIMA
    properties: tuple[tuple[str, str], ...] = ()

    @classmethod
    def decode(cls, r: Reader) -> CreateClient:
        cookie, version, vendor = r.take(4, "cookie"), r.take(2, "version"), r.take(2, "vendor")
        key, session_id = r.take(4, "client key"), r.u8("session id")
        properties = _read_properties(r)
        return cls(key, session_id, r.u16("mtu"), cookie, version, vendor, properties)

    def encode(self, w: Writer) -> None:
        _write_fixed(w, "cookie", self.cookie, 4)
        _write_fixed(w, "version", self.version, 2)
        _write_fixed(w, "vendor", self.vendor, 2)
        _write_fixed(w, "client key", self.client_key, 4)
        w.u8(self.session_id)
        _write_properties(w, self.properties)
        w.u16(self.mtu)


@dataclass(frozen=True, slots=True)
class StatusAgent:
    """The answer to CREATE_CLIENT; PX4 takes it only in a message stamped with its session id (0x81)."""

    status: int = STATUS_OK
    implementation_status: int = 0
    cookie: bytes = XRCE_COOKIE
    version: bytes = XRCE_VERSION
    vendor: bytes = VENDOR_EPROSIMA
    properties: tuple[tuple[str, str], ...] = ()

    @classmethod
    def decode(cls, r: Reader) -> StatusAgent:
        status, impl = r.u8("status"), r.u8("implementation status")
        cookie, version, vendor = r.take(4, "cookie"), r.take(2, "version"), r.take(2, "vendor")
        return cls(status, impl, cookie, version, vendor, _read_properties(r))

    def encode(self, w: Writer) -> None:
        w.u8(self.status)
        w.u8(self.implementation_status)
        _write_fixed(w, "cookie", self.cookie, 4)
        _write_fixed(w, "version", self.version, 2)
        _write_fixed(w, "vendor", self.vendor, 2)
        _write_properties(w, self.properties)


@dataclass(frozen=True, slots=True)
class GetInfo:
    """A ping: object 0xFFFD (the agent), info mask 2 (activity)."""

    request_id: int
    object_id: ObjectId = AGENT_OBJECT
    info_mask: int = INFO_ACTIVITY

    @classmethod
    def decode(cls, r: Reader) -> GetInfo:
        request_id, object_id = read_request(r)
        return cls(request_id, object_id, r.u32("info mask"))

    def encode(self, w: Writer) -> None:
        write_request(w, self.request_id, self.object_id)
        w.u32(self.info_mask)


@dataclass(frozen=True, slots=True)
class Info:
    """The ping answer. PX4 wants ``availability`` >= 1; in session ``implementation_status`` 1 (0 outside).
    Only the agent activity variant is carried (no configuration, no transport locators)."""

    request_id: int
    object_id: ObjectId = AGENT_OBJECT
    status: int = STATUS_OK
    implementation_status: int = 0
    availability: int | None = 1

    @classmethod
    def decode(cls, r: Reader) -> Info:
        request_id, object_id = read_request(r)
        status, impl = r.u8("status"), r.u8("implementation status")
        if r.boolean("configuration present"):
            raise XrceError("INFO with an object configuration is not supported")
        availability = None
        if r.boolean("activity present"):
            kind = r.u8("activity kind")
            if kind != ObjectKind.AGENT:
                raise XrceError(f"INFO activity of kind {kind:#x}: only the agent's (0xd) is supported")
            availability = r.i16("availability")
            if r.u32("address count") != 0:
                raise XrceError("INFO with transport locators is not supported")
        return cls(request_id, object_id, status, impl, availability)

    def encode(self, w: Writer) -> None:
        write_request(w, self.request_id, self.object_id)
        w.u8(self.status)
        w.u8(self.implementation_status)
        w.boolean(False)
        w.boolean(self.availability is not None)
        if self.availability is not None:
            w.u8(ObjectKind.AGENT)
            w.i16(self.availability)
            w.u32(0)


@dataclass(frozen=True, slots=True)
class Delete:
    """Delete an object; object 0xFFFE (the client) ends the session (PX4 after four unanswered pings)."""

    request_id: int
    object_id: ObjectId

    @classmethod
    def decode(cls, r: Reader) -> Delete:
        return cls(*read_request(r))

    def encode(self, w: Writer) -> None:
        write_request(w, self.request_id, self.object_id)


@dataclass(frozen=True, slots=True)
class Status:
    """The reply to CREATE or DELETE, naming the request it answers."""

    request_id: int
    object_id: ObjectId
    status: int = STATUS_OK
    implementation_status: int = 0

    @classmethod
    def decode(cls, r: Reader) -> Status:
        request_id, object_id = read_request(r)
        return cls(request_id, object_id, r.u8("status"), r.u8("implementation status"))

    def encode(self, w: Writer) -> None:
        write_request(w, self.request_id, self.object_id)
        w.u8(self.status)
        w.u8(self.implementation_status)


@dataclass(frozen=True, slots=True)
class Time:
    """DDS-XRCE Time_t: ``int32 seconds, uint32 nanoseconds``."""

    seconds: int
    nanoseconds: int

    @classmethod
    def from_ns(cls, ns: int) -> Time:
        seconds, nanoseconds = divmod(int(ns), 1_000_000_000)
        if not -(2**31) <= seconds < 2**31:
            raise XrceError(f"time {ns} ns does not fit an int32 of seconds")
        return cls(seconds, nanoseconds)

    def to_ns(self) -> int:
        return self.seconds * 1_000_000_000 + self.nanoseconds

    @classmethod
    def decode(cls, r: Reader) -> Time:
        return cls(r.i32("seconds"), r.u32("nanoseconds"))

    def encode(self, w: Writer) -> None:
        w.i32(self.seconds)
        w.u32(self.nanoseconds)


@dataclass(frozen=True, slots=True)
class Timestamp:
    """The client's clock when it sent this (t0)."""

    transmit: Time

    @classmethod
    def decode(cls, r: Reader) -> Timestamp:
        return cls(Time.decode(r))

    def encode(self, w: Writer) -> None:
        self.transmit.encode(w)


@dataclass(frozen=True, slots=True)
class TimestampReply:
    """The agent's transmit (t2) and receive (t1) times and the client's originate time (t0) echoed."""

    transmit: Time
    receive: Time
    originate: Time

    @classmethod
    def decode(cls, r: Reader) -> TimestampReply:
        return cls(Time.decode(r), Time.decode(r), Time.decode(r))

    def encode(self, w: Writer) -> None:
        self.transmit.encode(w)
        self.receive.encode(w)
        self.originate.encode(w)
