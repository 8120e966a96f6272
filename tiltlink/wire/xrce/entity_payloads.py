"""The CREATE submessage: one DDS entity (participant, topic, publisher, subscriber, data writer / reader,
requester / replier, ...) described by reference, as XML or as a binary blob (``entity_binary`` decodes blobs).

PX4 creates its participant by XML (``UXRCE_DDS_PTCFG`` = 0) or by reference (= 2), everything else in binary,
each with the REPLACE creation flag. The parent (participant, publisher or subscriber id) follows the
representation; a participant carries its domain id instead.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import IntEnum

from tiltlink.wire.xrce.cursor import Reader, Writer
from tiltlink.wire.xrce.errors import XrceError
from tiltlink.wire.xrce.objects import ObjectId, ObjectKind
from tiltlink.wire.xrce.session_payloads import read_request, write_request

FLAG_REUSE = 0x02
FLAG_REPLACE = 0x04


class RepresentationFormat(IntEnum):
    REFERENCE = 1
    XML = 2
    BINARY = 3


# Which representation formats each kind may use (DDS-XRCE 1.0 ObjectVariant), and whether a parent id follows.
_FORMATS_3 = frozenset(RepresentationFormat)
_BIN_XML = frozenset({RepresentationFormat.XML, RepresentationFormat.BINARY})
_REF_XML = frozenset({RepresentationFormat.REFERENCE, RepresentationFormat.XML})
_VARIANTS: dict[int, tuple[frozenset[RepresentationFormat], bool]] = {
    ObjectKind.PARTICIPANT: (_FORMATS_3, False),
    ObjectKind.TOPIC: (_FORMATS_3, True),
    ObjectKind.PUBLISHER: (_BIN_XML, True),
    ObjectKind.SUBSCRIBER: (_BIN_XML, True),
    ObjectKind.DATAWRITER: (_FORMATS_3, True),
    ObjectKind.DATAREADER: (_FORMATS_3, True),
    ObjectKind.REQUESTER: (_FORMATS_3, True),
    ObjectKind.REPLIER: (_FORMATS_3, True),
    ObjectKind.TYPE: (_REF_XML, False),
    ObjectKind.QOSPROFILE: (_REF_XML, False),
    ObjectKind.APPLICATION: (_REF_XML, False),
}


@dataclass(frozen=True, slots=True)
class Representation:
    """``value``: the reference or XML text (str) or the binary blob (bytes), by ``format``."""

    format: int
    value: str | bytes

    @property
    def text(self) -> str | None:
        return self.value if isinstance(self.value, str) else None

    @property
    def blob(self) -> bytes | None:
        return self.value if isinstance(self.value, bytes) else None


@dataclass(frozen=True, slots=True)
class Create:
    """``kind``: the variant's kind byte (PX4 sets it equal to ``object_id.kind``); ``parent``: the participant
    (topic, publisher, subscriber, requester, replier), publisher (data writer) or subscriber (data reader);
    ``domain_id``: participants only."""

    request_id: int
    object_id: ObjectId
    kind: int
    representation: Representation
    parent: ObjectId | None = None
    domain_id: int | None = None
    reuse: bool = False
    replace: bool = True

    @property
    def flags(self) -> int:
        return (FLAG_REUSE if self.reuse else 0) | (FLAG_REPLACE if self.replace else 0)

    @classmethod
    def decode(cls, r: Reader, flags: int) -> Create:
        request_id, object_id = read_request(r)
        kind = r.u8("object kind")
        if kind not in _VARIANTS:
            raise XrceError(f"CREATE of object kind {kind:#x} is not supported")
        allowed, has_parent = _VARIANTS[kind]
        fmt = r.u8("representation format")
        if fmt not in allowed:
            raise XrceError(f"CREATE {ObjectKind(kind).name}: representation format {fmt} not allowed")
        value: str | bytes
        if fmt == RepresentationFormat.BINARY:
            value = r.octets("binary representation")
        else:
            value = r.string("reference" if fmt == RepresentationFormat.REFERENCE else "XML")
        parent = ObjectId.from_bytes(r.take(2, "parent id")) if has_parent else None
        domain = r.i16("domain id") if kind == ObjectKind.PARTICIPANT else None
        reuse, replace = bool(flags & FLAG_REUSE), bool(flags & FLAG_REPLACE)
        return cls(request_id, object_id, kind, Representation(fmt, value), parent, domain, reuse, replace)

    def encode(self, w: Writer) -> None:
        if self.kind not in _VARIANTS:
            raise XrceError(f"CREATE of object kind {self.kind:#x} is not supported")
        allowed, has_parent = _VARIANTS[self.kind]
        rep = self.representation
        if rep.format not in allowed or isinstance(rep.value, bytes) != (rep.format == RepresentationFormat.BINARY):
            raise XrceError(f"CREATE {ObjectKind(self.kind).name}: representation {rep.format} / {type(rep.value)}")
        if has_parent != (self.parent is not None):
            raise XrceError(f"CREATE {ObjectKind(self.kind).name}: parent {'missing' if has_parent else 'unexpected'}")
        write_request(w, self.request_id, self.object_id)
        w.u8(self.kind)
        w.u8(rep.format)
        if isinstance(rep.value, bytes):
            w.octets(rep.value)
        else:
            w.string(rep.value)
        if self.parent is not None:
            w.raw(self.parent.to_bytes())
        if self.kind == ObjectKind.PARTICIPANT:
            w.i16(self.domain_id or 0)


_XML_NAME = re.compile(r"<name>\s*([^<]*?)\s*</name>")


def participant_name_from_xml(xml: str) -> str | None:
    """The ``<name>`` of a participant's XML (PX4: ``px4_3/px4_micro_xrce_dds``, or ``/px4_micro_xrce_dds``
    without a namespace), or None."""
    match = _XML_NAME.search(xml)
    return match.group(1) if match else None
