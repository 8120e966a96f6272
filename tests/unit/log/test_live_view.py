"""The live view (``--live``): a real WebSocket client speaking the Foxglove protocol connects to the
`LiveServer` a Recorder tees to, subscribes, receives the flight's messages and decodes them against the
advertised schemas; the live channels are the MCAP's channels, with the same log times."""

from __future__ import annotations

import asyncio
import itertools
import json
import threading
import time
from pathlib import Path
from typing import Any

import jsonschema
import pytest

from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.live import LiveServer, LiveUnavailable
from tiltlink.log.live_client import Received, collect
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder

CYCLES = 1500  # 1.5 s of log time at 1 kHz: 75 messages per channel at the live view's 50 Hz
# a frame channel is advertised at its first frame: the client subscribes a moment later (the flight runs unpaced)
WANTED = {"/tiltlink/errors": 70, "/tf": 70, "/mavlink/in/ATTITUDE_QUATERNION": 30, "/events": 2}


def test_a_websocket_client_receives_the_recorded_channels(tmp_path: Path) -> None:
    live = LiveServer(port=0)
    got: list[Received] = []
    client = threading.Thread(
        target=lambda: got.append(asyncio.run(collect(live.url, 20.0, set(WANTED), until=WANTED))), daemon=True
    )
    path = tmp_path / "live.mcap"
    with Recorder(path, demo_metadata(), mirror=live) as rec:
        client.start()
        time.sleep(1.0)  # connected and subscribed to the channels advertised so far
        rec.event(0, "INFO", "connected")
        rec.event(1, "INFO", "armed")  # 1 ns apart: /events is never thinned
        demo_flight(rec, cycles=CYCLES, events=False)
        client.join(timeout=20.0)
    assert got, "the client did not finish"
    received = got[0]
    assert received.server_info["op"] == "serverInfo"
    log = read_log(path)
    assert set(received.channels) == set(log.channels)  # the same channels as the file, lazily added ones too
    for topic, ch in received.channels.items():
        assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema"
        assert ch["schemaName"] == log.channels[topic].schema_name
    for topic, n in WANTED.items():
        messages = received.messages.get(topic, [])
        assert n <= len(messages) <= max(n, CYCLES // 20 + 1), (topic, len(messages))  # thinned to 50 Hz
        gaps = [b[0] - a[0] for a, b in itertools.pairwise(messages)]
        assert topic == "/events" or min(gaps) >= 20_000_000, topic
        validator = jsonschema.Draft202012Validator(json.loads(received.channels[topic]["schema"]))
        file_times = set(log.times(topic))
        for log_time, payload in messages:
            msg = json.loads(payload)
            assert not list(validator.iter_errors(msg)), topic
            assert log_time in file_times  # the MCAP's log time
    assert live.sent >= sum(WANTED.values())
    live.close()  # idempotent (the recorder closed it)


def test_a_port_in_use_is_one_clear_error() -> None:
    first = LiveServer(port=0)
    try:
        with pytest.raises(LiveUnavailable, match="cannot serve the live view"):
            LiveServer(port=first.port)
    finally:
        first.close()


async def _handshake(url: str, subprotocols: list[str]) -> tuple[str | None, dict[str, Any]]:
    """Open the live view offering ``subprotocols`` (in that order); return the one the server chose and its
    first message (serverInfo)."""
    import websockets

    async with websockets.connect(url, subprotocols=subprotocols) as ws:  # type: ignore[arg-type]
        first = await asyncio.wait_for(ws.recv(), timeout=5.0)
        return ws.subprotocol, json.loads(first)


# What the viewers offer (Sec-WebSocket-Protocol), from their sources: Lichtblick >= 1.22.0 offers the old name
# then the new one (lichtblick-suite/lichtblick#819); Lichtblick <= 1.21 and foxglove-websocket-era clients
# only the old one; current Foxglove the new one.
LICHTBLICK_NEW = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
LICHTBLICK_OLD = ["foxglove.websocket.v1"]


def test_which_viewers_connect_lichtblick_from_1_22() -> None:
    """foxglove-sdk's server accepts only ``foxglove.sdk.v1`` (it has no option for the old name): Lichtblick
    from 1.22.0 and current Foxglove connect, a client offering only ``foxglove.websocket.v1`` (Lichtblick
    1.21 and older) is refused with HTTP 400. If this test fails because the old name is accepted, the
    README's "Live" paragraph can say every Lichtblick connects."""
    import websockets

    live = LiveServer(port=0)
    try:
        for offered in (LICHTBLICK_NEW, ["foxglove.sdk.v1"]):
            chosen, info = asyncio.run(_handshake(live.url, offered))
            assert chosen == "foxglove.sdk.v1" and info["op"] == "serverInfo", offered
        with pytest.raises(websockets.InvalidStatus, match="400"):
            asyncio.run(_handshake(live.url, LICHTBLICK_OLD))
    finally:
        live.close()
