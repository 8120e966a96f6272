"""A minimal Foxglove WebSocket protocol client: what Foxglove does when it connects to the live view
(`tiltlink.log.live`). ``python -m tiltlink.log.live_client ws://127.0.0.1:8765 --seconds 5`` subscribes to every
channel and prints one JSON object (messages received per topic): a check of ``--live`` without a viewer, used by
the tests and by ``bench.closed_loop`` as the viewer. It needs ``websockets`` (the ``dev`` extra), imported when
`collect` runs, so importing this module never fails.

Protocol: offered as ``foxglove.sdk.v1`` (what foxglove-sdk's server accepts; current Foxglove offers it) and
``foxglove.websocket.v1`` (the older name, same messages). The server sends ``serverInfo`` then ``advertise``
(channels: id, topic, encoding, schemaName, schema, schemaEncoding) as JSON text; the client sends
``subscribe`` with its own subscription ids; each message arrives as a binary frame: opcode 0x01, uint32
subscription id, uint64 log time [ns], payload (here JSON).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import struct
import sys
import time
from dataclasses import dataclass, field
from typing import Any

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01
_HEAD = struct.Struct("<BIQ")


@dataclass
class Received:
    """What a client saw: server info, the advertised channels by topic, and the messages by topic."""

    server_info: dict[str, Any] = field(default_factory=dict)
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)  # topic -> (log time, payload)


async def collect(
    url: str, seconds: float, topics: set[str] | None = None, until: dict[str, int] | None = None
) -> Received:
    """Connect, subscribe to ``topics`` (every channel when None) as they are advertised, and receive for up
    to ``seconds`` [s], until ``until[topic]`` messages arrived on each of its topics, or until the server
    closes the connection."""
    import websockets  # the dev extra's client; the live view itself serves through foxglove-sdk

    got = Received()
    by_sub: dict[int, str] = {}
    deadline = time.monotonic() + seconds
    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as ws:
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic()))
            except (TimeoutError, websockets.ConnectionClosed):  # the server stopped: done
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "serverInfo":
                    got.server_info = msg
                elif msg.get("op") == "advertise":
                    subs = []
                    for ch in msg["channels"]:
                        got.channels[ch["topic"]] = ch
                        if topics is None or ch["topic"] in topics:
                            sub_id = len(by_sub) + 1
                            by_sub[sub_id] = ch["topic"]
                            subs.append({"id": sub_id, "channelId": ch["id"]})
                    if subs:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            if frame and frame[0] == MESSAGE_DATA:
                _, sub_id, log_time = _HEAD.unpack_from(frame, 0)
                topic = by_sub.get(sub_id)
                if topic is not None:
                    got.messages.setdefault(topic, []).append((log_time, bytes(frame[_HEAD.size :])))
            if until and all(len(got.messages.get(t, ())) >= n for t, n in until.items()):
                break
    return got


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tiltlink.log.live_client", description=__doc__.split("\n")[0])
    ap.add_argument("url")
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--topic", action="append", help="subscribe to this topic only (repeatable; default: all)")
    args = ap.parse_args(argv)
    got = asyncio.run(collect(args.url, args.seconds, set(args.topic) if args.topic else None))
    print(json.dumps({"channels": len(got.channels), "messages": {t: len(m) for t, m in got.messages.items()}}))
    return 0


__all__ = ["Received", "collect", "main"]


if __name__ == "__main__":
    sys.exit(main())
