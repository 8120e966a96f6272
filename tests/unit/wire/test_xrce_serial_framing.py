"""Micro XRCE-DDS's serial framing (``tiltlink.wire.xrce.serial_framing``): the CRC against its catalogue check
value and an independent bit-by-bit implementation, frames built by hand from the format, escapes, and a decoder
fed garbage, half frames, bad CRCs and frames for another address."""

from __future__ import annotations

import random

import pytest

from tiltlink.wire.xrce.serial_framing import (
    AGENT_ADDRESS,
    CLIENT_ADDRESS,
    FrameDecoder,
    crc16,
    encode_frame,
)


def _crc_bitwise(data: bytes) -> int:
    """CRC-16/ARC from its definition: poly 0x8005 (reflected 0xA001), init 0, reflected in and out, no xorout."""
    crc = 0
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def test_crc_is_crc16_arc() -> None:
    assert crc16(b"123456789") == 0xBB3D  # the catalogue's check value of CRC-16/ARC
    rng = random.Random(1)
    for _ in range(50):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))
        assert crc16(data) == _crc_bitwise(data)


def test_crc_table_matches_eprosimas_entries() -> None:
    # entries 1, 128 and 255 of the client's crc16_table: the table of one byte's CRC
    assert (crc16(b"\x01"), crc16(b"\x80"), crc16(b"\xff")) == (0xC0C1, 0xA001, 0x4040)


def test_golden_frame_without_escapes() -> None:
    frame = encode_frame(b"123456789", AGENT_ADDRESS, CLIENT_ADDRESS)
    assert frame == bytes.fromhex("7e 00 01 09 00") + b"123456789" + bytes.fromhex("3d bb")


def test_golden_frame_with_escapes() -> None:
    payload = b"\x7e\x7d\x01"
    crc = _crc_bitwise(payload)
    frame = encode_frame(payload, CLIENT_ADDRESS, AGENT_ADDRESS)
    crc_bytes = bytes((crc & 0xFF, crc >> 8)).replace(b"\x7d", b"\x7d\x5d").replace(b"\x7e", b"\x7d\x5e")
    assert frame == bytes.fromhex("7e 01 00 03 00 7d 5e 7d 5d 01") + crc_bytes
    assert b"\x7e" not in frame[1:]


def test_decoder_takes_frames_split_anywhere() -> None:
    rng = random.Random(2)
    payloads = [bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300))) for _ in range(30)]
    stream = b"".join(encode_frame(p, CLIENT_ADDRESS, AGENT_ADDRESS) for p in payloads)
    dec = FrameDecoder(AGENT_ADDRESS)
    got = []
    i = 0
    while i < len(stream):
        n = rng.randrange(1, 40)
        got += dec.feed(stream[i : i + n])
        i += n
    assert [f.payload for f in got] == payloads and all(f.source == CLIENT_ADDRESS for f in got)
    assert dec.dropped == 0 and dec.garbage == 0


def test_decoder_survives_garbage_and_a_half_frame() -> None:
    good = encode_frame(b"hello xrce", CLIENT_ADDRESS, AGENT_ADDRESS)
    half = encode_frame(b"this frame is cut in the middle", CLIENT_ADDRESS, AGENT_ADDRESS)[:12]
    dec = FrameDecoder(AGENT_ADDRESS)
    got = dec.feed(b"\x00\xffnoise\x7d" + good + half + good + b"tail garbage")
    assert [f.payload for f in got] == [b"hello xrce", b"hello xrce"]
    assert dec.truncated == 1 and dec.garbage > 0
    assert [f.payload for f in dec.feed(good)] == [b"hello xrce"]


def test_decoder_drops_bad_crc_other_address_and_too_long() -> None:
    dec = FrameDecoder(AGENT_ADDRESS, max_payload=64)
    bad = bytearray(encode_frame(b"abcdef", CLIENT_ADDRESS, AGENT_ADDRESS))
    bad[7] ^= 0x01  # a payload bit flipped on the line
    other = encode_frame(b"abcdef", CLIENT_ADDRESS, 5)
    long = encode_frame(bytes(100), CLIENT_ADDRESS, AGENT_ADDRESS)
    good = encode_frame(b"ok", CLIENT_ADDRESS, AGENT_ADDRESS)
    got = dec.feed(bytes(bad) + other + long + good)
    assert [f.payload for f in got] == [b"ok"]
    assert (dec.bad_crc, dec.other_address, dec.too_long) == (1, 1, 1)


def test_a_lone_escape_at_the_end_waits_for_its_byte() -> None:
    frame = encode_frame(b"\x7e", CLIENT_ADDRESS, AGENT_ADDRESS)  # 7e 01 00 01 00 7d 5e crc crc
    dec = FrameDecoder(AGENT_ADDRESS)
    assert dec.feed(frame[:6]) == []
    assert [f.payload for f in dec.feed(frame[6:])] == [b"\x7e"]


def test_other_escaped_bytes_decode_as_the_receiver_does() -> None:
    payload = b"A"
    crc = crc16(payload)
    raw = b"\x7e\x01\x00\x01\x00" + b"\x7d" + bytes((ord("A") ^ 0x20,)) + bytes((crc & 0xFF, crc >> 8))
    assert [f.payload for f in FrameDecoder(AGENT_ADDRESS).feed(raw)] == [b"A"]


def test_encode_refuses_what_the_length_cannot_say() -> None:
    with pytest.raises(ValueError):
        encode_frame(bytes(70000), 0, 1)
