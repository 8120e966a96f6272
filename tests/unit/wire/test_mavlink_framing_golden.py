"""Golden vectors for the fast MAVLink 2 framing (tiltlink.wire.mavlink_framing), with pymavlink as the outside
reference: for every message either side packs on its hot path, ``FramePacker.pack`` gives the bytes pymavlink's
``MAVLink.send`` writes, and ``FrameParser`` gives back the values pymavlink decodes."""

from __future__ import annotations

import math
import random

import pytest

from tiltlink.wire.mavlink import Outbox, mavlink
from tiltlink.wire.mavlink_framing import FramePacker, FrameParser, split_actuator_frames

#: every message packed by FramePacker: the bridge's three set points, the SITL's two per-step messages, HEARTBEAT
FAST = [
    mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS,
    mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
    mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET,
    mavlink.MAVLINK_MSG_ID_HIL_SENSOR,
    mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION,
    mavlink.MAVLINK_MSG_ID_HEARTBEAT,
]

_INT_RANGES = {
    "int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767), "uint16_t": (0, 65535),
    "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1), "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}  # fmt: skip


def _field(rng: random.Random, ftype: str, zero: bool) -> float | int:
    if zero:
        return 0.0 if ftype in ("float", "double") else 0
    if ftype in ("float", "double"):
        return rng.choice([0.0, -0.0, 1.0, rng.uniform(-1e3, 1e3), math.inf, -math.inf, 1e-40])
    lo, hi = _INT_RANGES[ftype]
    return rng.choice([0, lo, hi, rng.randint(lo, hi)])


def _random_message(rng: random.Random, msg_id: int, zero_tail: bool) -> object:
    """A pymavlink message with random field values (``zero_tail``: the fields last on the wire are zero, so the
    payload is truncated)."""
    cls = mavlink.mavlink_map[msg_id]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    wire_pos = {name: k for k, name in enumerate(cls.ordered_fieldnames)}
    args = []
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        zero = zero_tail and wire_pos[name] >= len(cls.ordered_fieldnames) // 2
        n = lengths[name]
        args.append([_field(rng, ftype, zero) for _ in range(n)] if n else _field(rng, ftype, zero))
    return cls(*args)


def _wire_values(msg: object) -> tuple:
    out: list = []
    for name in type(msg).ordered_fieldnames:
        v = getattr(msg, name)
        out.extend(v if isinstance(v, list) else [v])
    return tuple(out)


@pytest.mark.parametrize("msg_id", FAST, ids=lambda i: mavlink.mavlink_map[i].msgname)
def test_packer_bytes_equal_pymavlink_send(msg_id: int) -> None:
    rng = random.Random(msg_id)
    out = Outbox()
    mav = mavlink.MAVLink(out, srcSystem=1, srcComponent=200)
    packer = FramePacker(msg_id)
    for k in range(300):
        msg = _random_message(rng, msg_id, zero_tail=k % 3 == 0)
        seq = mav.seq
        mav.send(msg)
        assert packer.pack(_wire_values(msg), seq, 1, 200) == bytes(out.buf), k
        out.buf.clear()


def test_an_all_zero_payload_keeps_one_byte_as_pymavlink_does() -> None:
    out = Outbox()
    mav = mavlink.MAVLink(out, srcSystem=3, srcComponent=4)
    msg = mavlink.MAVLink_heartbeat_message(0, 0, 0, 0, 0, 0)
    msg.mavlink_version = 0
    mav.send(msg)
    frame = FramePacker(mavlink.MAVLINK_MSG_ID_HEARTBEAT).pack((0,) * 6, 0, 3, 4)
    assert frame == bytes(out.buf) and frame[1] == 1


@pytest.mark.parametrize("msg_id", FAST, ids=lambda i: mavlink.mavlink_map[i].msgname)
def test_parser_reads_back_what_pymavlink_decodes(msg_id: int) -> None:
    rng = random.Random(100 + msg_id)
    packer, parser = FramePacker(msg_id), FrameParser()
    for k in range(100):
        msg = _random_message(rng, msg_id, zero_tail=k % 2 == 0)
        frame = packer.pack(_wire_values(msg), k & 0xFF, 1, 1)
        ((got, got_id, sysid, compid),) = parser.feed(frame)
        ref = mavlink.MAVLink(None).parse_buffer(frame)[0]
        assert (got, got_id, sysid, compid) == (frame, msg_id, 1, 1)
        assert parser.decode(got, got_id).to_dict() == ref.to_dict()


def test_the_actuator_reader_takes_only_checked_actuator_frames() -> None:
    packer = FramePacker(mavlink.MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS)
    values = (123456, 1, *([0.5] * 4), *([0.0] * 12), 129)
    good = packer.pack(values, 7, 255, 190)
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    heartbeat = FramePacker(mavlink.MAVLINK_MSG_ID_HEARTBEAT).pack((0, 2, 12, 0, 3, 3), 8, 255, 190)
    for tail in (bytes(bad), heartbeat, good[:20]):
        msgs, used = split_actuator_frames(good + tail)
        assert used == len(good) and len(msgs) == 1
    ((m,),) = [split_actuator_frames(good)[0]]
    assert (m.time_usec, m.flags, m.mode, m.controls[:5]) == (123456, 1, 129, (0.5, 0.5, 0.5, 0.5, 0.0))
    assert (m.get_srcSystem(), m.get_srcComponent()) == (255, 190)
