"""The log record of a signed MAVLink frame keeps it without its signature block (the signing spec keeps
signatures out of logs); an unsigned frame is recorded as it came (``RecordBuilder``'s shortcut for it)."""

from __future__ import annotations

from tiltlink.link.mavlink.records import RecordBuilder
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.mavlink_framing import FrameParser, RawMessage
from tiltlink.wire.signing import Signing, strip_signature


def raw_message(frame: bytes) -> RawMessage:
    parser = FrameParser()
    ((checked, msg_id, sysid, compid),) = parser.feed(frame)
    return RawMessage(parser, checked, msg_id, sysid, compid)


def test_a_signed_frame_is_recorded_without_its_signature_and_an_unsigned_one_as_it_is() -> None:
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    unsigned = bytes(
        mavlink.MAVLink_attitude_quaternion_message(5, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, [0.0] * 4).pack(enc)
    )
    signed = Signing(bytes(range(32)), 0).sign_packed(unsigned, 1_000_000)
    builder = RecordBuilder()
    plain, stripped = builder.record(raw_message(unsigned)), builder.record(raw_message(signed))
    assert len(signed) == len(unsigned) + 13 and signed[2] & 1
    assert stripped.raw == strip_signature(signed) and len(stripped.raw) == len(unsigned) and not stripped.raw[2] & 1
    assert plain.raw == unsigned
    assert stripped.fields == plain.fields and stripped.fields["rollspeed"] == 0.10000000149011612
