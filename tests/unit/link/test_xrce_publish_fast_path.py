"""``Session.publish``'s best-effort DATA datagram, written out for the set points, equals the generic encoder's
(``encode_datagram`` of the header and a ``Data`` payload) byte for byte, with and without the client key."""

from __future__ import annotations

import random

import pytest

from tiltlink.link.xrce.session import AgentSession, ReaderRoute
from tiltlink.wire.xrce.codec import encode_datagram
from tiltlink.wire.xrce.data_payloads import Data
from tiltlink.wire.xrce.message import STREAM_BEST_EFFORT, STREAM_RELIABLE, MessageHeader
from tiltlink.wire.xrce.objects import ObjectId


def _session(session_id: int, key: bytes | None) -> AgentSession:
    s = AgentSession()
    s.connected, s.address, s.session_id, s.client_key = True, ("127.0.0.1", 1), session_id, key
    return s


@pytest.mark.parametrize(("session_id", "key"), [(0x81, None), (0x01, b"\x11\x22\x33\x44"), (0x7F, b"abcd")])
def test_best_effort_data_equals_the_generic_encoder(
    session_id: int, key: bytes | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    def generic(*a: object) -> bytes:
        raise AssertionError("the fast path was not taken")

    monkeypatch.setattr("tiltlink.link.xrce.session.encode_datagram", generic)
    rng = random.Random(session_id)
    s = _session(session_id, key)
    for k in range(50):
        stream = rng.randrange(STREAM_BEST_EFFORT, STREAM_RELIABLE)
        route = ReaderRoute(ObjectId(rng.randrange(0x1000), rng.randrange(16)), rng.randrange(0x10000), stream)
        s.routes["/fmu/in/topic"] = route
        body = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 120)))
        seq = s.best_effort_out.next_seq
        got = s.publish("/fmu/in/topic", body, 0)
        header = MessageHeader(session_id, stream, seq, key if session_id < 0x80 else None)
        assert got == encode_datagram(header, [Data(route.request_id, route.reader_id, body)]), k


def test_a_missing_client_key_still_fails_as_the_generic_encoder_does() -> None:  # (the generic path)
    s = _session(0x01, None)
    s.routes["/fmu/in/topic"] = ReaderRoute(ObjectId(1, 1), 7, STREAM_BEST_EFFORT)
    with pytest.raises(Exception, match="client key"):
        s.publish("/fmu/in/topic", b"x", 0)
