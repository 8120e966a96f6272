"""Decoding arbitrary, truncated or mutated bytes raises only XrceError (never IndexError, struct.error ...)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.harness import xrce_golden as g
from tiltlink.wire.xrce import XrceError, decode_message, decode_payload
from tiltlink.wire.xrce.entity_binary import (
    EndpointBinary,
    GroupBinary,
    ParticipantBinary,
    ServiceBinary,
    TopicBinary,
)
from tiltlink.wire.xrce.message import Submessage, SubmessageId

GOLDEN = [v for k, v in vars(g).items() if k.isupper() and isinstance(v, bytes)]


def decode_all(datagram: bytes) -> None:
    try:
        msg = decode_message(datagram)
    except XrceError:
        return
    for sub in msg.submessages:
        try:
            decode_payload(sub)
        except XrceError:
            pass


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300))
def test_arbitrary_datagrams(data: bytes) -> None:
    decode_all(data)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(GOLDEN), st.data())
def test_truncated_and_mutated_golden_datagrams(datagram: bytes, data: st.DataObject) -> None:
    cut = data.draw(st.integers(0, len(datagram)))
    decode_all(datagram[:cut])
    flips = data.draw(st.lists(st.tuples(st.integers(0, len(datagram) - 1), st.integers(0, 255)), max_size=4))
    mutated = bytearray(datagram)
    for pos, value in flips:
        mutated[pos] = value
    decode_all(bytes(mutated))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(list(SubmessageId)), st.integers(0, 255), st.binary(max_size=120))
def test_arbitrary_payloads_of_every_submessage_kind(sub_id: int, flags: int, payload: bytes) -> None:
    try:
        decode_payload(Submessage(sub_id, flags, payload))
    except XrceError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=120))
def test_arbitrary_entity_blobs(blob: bytes) -> None:
    for decode in (
        ParticipantBinary.decode,
        TopicBinary.decode,
        GroupBinary.decode,
        ServiceBinary.decode,
        lambda b: EndpointBinary.decode(b, reader=True),
        lambda b: EndpointBinary.decode(b, reader=False),
    ):
        try:
            decode(blob)
        except XrceError:
            pass


def test_a_length_past_the_datagram_is_named() -> None:
    datagram = bytes.fromhex("81010000" + "0701ff00" + "0000")
    with pytest.raises(XrceError, match=r"length 255 runs past the datagram's end \(2 bytes left\)"):
        decode_message(datagram)
