"""The live view: the recorder's channels served while flying with the Foxglove WebSocket protocol
(``foxglove-sdk``), so Foxglove connects to ``ws://127.0.0.1:8765`` during the flight.

`LiveServer` is a `tiltlink.log.protocol.MessageMirror`: the Recorder hands it each channel as it is registered
and each message already JSON-encoded for the MCAP file. The WebSocket server runs in its own process
(``python -m tiltlink.log.live``, at nice `SERVER_NICE`, started and ended by its PID): in the bridge's process
a subscribed viewer's traffic (the SDK's threads, and the interpreter lock a Python thread handing messages to
the SDK holds) competes with the control thread. The control thread only thins, appends each message to a
buffer and writes the buffer to a pipe every `BATCH_NS` of log time (one non-blocking ``os.write``, so the
server and the viewer wake 50 times a second rather than once per message); when the server falls behind,
what the pipe does not take waits in order up to a second's worth and later messages are dropped and counted,
never waited for. Each channel is served at up to ``max_hz`` (default `LIVE_HZ`, 50 Hz: a screen shows no
more; ``/events`` is never thinned); the MCAP file has every message.

Viewers: foxglove-sdk's server accepts the WebSocket subprotocol ``foxglove.sdk.v1`` only (no option for the
older name ``foxglove.websocket.v1``, same messages): current Foxglove and Lichtblick from v1.22.0 connect,
Lichtblick v1.21 and older are refused with HTTP 400 (``tests/unit/log/test_live_view.py``).

Pipe records: ``<B kind><I channel id><Q log time [ns]><I length>`` then the payload; kind 1 registers a
channel (payload: topic, schema name and schema, NUL-separated), kind 2 is a message.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import struct
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, BinaryIO

from tiltlink.extras import missing_extra

DEFAULT_PORT = 8765
#: [Hz] the most messages a second the live view serves per channel
LIVE_HZ = 50.0
#: channels served whole, however fast (sparse, and every message matters)
UNTHINNED = frozenset({"/events"})
#: the server process's nice increment: it yields the CPU to the control loop and the simulator
SERVER_NICE = 10
#: [ns of log time] the control thread hands the buffered messages to the pipe this often
BATCH_NS = 20_000_000
_HEAD = struct.Struct("<BIQI")
_CHANNEL, _MESSAGE = 1, 2
_F_SETPIPE_SZ = 1031  # Linux fcntl: a 1 MiB pipe holds about a second of the thinned stream
_BACKLOG = 1 << 20  # [bytes] kept for a server that fell behind, beyond what the pipe holds


class LiveUnavailable(RuntimeError):
    """foxglove-sdk is not installed, or the server could not start (port in use)."""


class LiveServer:
    """The live view's server process and the pipe to it, for ``Recorder(mirror=...)``.

    ``port`` 0 picks a free port (``port`` holds the one bound); ``max_hz`` per channel (0: every message).
    ``dropped`` counts messages not served because the server fell behind. ``close()`` ends the process.
    """

    def __init__(
        self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, name: str = "tiltlink", max_hz: float = LIVE_HZ
    ) -> None:
        argv = [sys.executable, "-m", "tiltlink.log.live", "--host", host, "--port", str(port), "--name", name]
        root = str(Path(__file__).resolve().parents[2])  # where this tiltlink is imported from
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (root, os.environ.get("PYTHONPATH")) if p)}
        self._proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env)
        assert self._proc.stdin is not None and self._proc.stdout is not None
        line = self._proc.stdout.readline().decode(errors="replace").strip()
        if not line.startswith("ready "):
            self._proc.wait(timeout=5.0)
            raise LiveUnavailable(line.removeprefix("error: ") or f"the live server exited ({self._proc.returncode})")
        self.host = host
        self.port = int(line.split()[1])
        self._fd = self._proc.stdin.fileno()
        with contextlib.suppress(OSError, ValueError):
            import fcntl

            fcntl.fcntl(self._fd, _F_SETPIPE_SZ, 1 << 20)
        os.set_blocking(self._fd, False)
        self._pending = b""  # what the pipe has not taken yet, in order
        self._batch: list[bytes] = []  # records since the last write
        self._batch_ns = -(2**62)  # log time of the last write [ns]
        self.sent = 0  # messages written to the server
        self.dropped = 0
        self._interval_ns = int(1e9 / max_hz) if max_hz > 0 else 0
        self._slots: dict[int, list[int]] = {}  # channel id -> [log time of the last message served, interval]
        self._closed = False

    @property
    def pid(self) -> int:
        """The server process's id."""
        return self._proc.pid

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    # --- MessageMirror (control thread) ----------------------------------------------------------------------
    def add_channel(self, channel_id: int, topic: str, schema_name: str, schema: bytes) -> None:
        self._slots[channel_id] = [-(2**62), 0 if topic in UNTHINNED else self._interval_ns]
        payload = b"\0".join((topic.encode(), schema_name.encode(), schema))
        self._batch.append(_HEAD.pack(_CHANNEL, channel_id, 0, len(payload)) + payload)
        self._write()  # advertised at once (rare): a viewer subscribes before the channel's first message

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        slot = self._slots[channel_id]
        since = log_time_ns - slot[0]
        if 0 <= since < slot[1]:  # thinned to max_hz (a clock that went back restarts it)
            return
        slot[0] = log_time_ns
        self._batch.append(_HEAD.pack(_MESSAGE, channel_id, log_time_ns, len(data)) + data)
        if not 0 <= log_time_ns - self._batch_ns < BATCH_NS:
            self._batch_ns = log_time_ns
            self._write()

    def _write(self) -> None:
        """Hand the batch to the pipe without waiting. What the pipe does not take waits, in order, while it is
        under `_BACKLOG` bytes; past that new messages are dropped (the server fell behind; channel records are
        always kept)."""
        if self._closed or not (self._batch or self._pending):
            return
        batch, self._batch = self._batch, []
        if len(self._pending) > _BACKLOG:
            kept = [r for r in batch if r[0] == _CHANNEL]
            self.dropped += len(batch) - len(kept)
            batch = kept
        self.sent += sum(1 for r in batch if r[0] == _MESSAGE)
        data = self._pending + b"".join(batch)
        try:
            n = os.write(self._fd, data)
        except BlockingIOError:
            n = 0
        except OSError:  # the server process is gone: the flight goes on without the live view
            self._closed = True
            return
        self._pending = data[n:]

    def close(self) -> None:
        """Write what is pending, end the pipe and wait for the server process (by its PID). Idempotent."""
        if self._proc.poll() is None and not self._closed:
            data = self._pending + b"".join(self._batch)
            self._closed = True
            with contextlib.suppress(OSError):
                os.set_blocking(self._fd, True)
                while data:
                    data = data[os.write(self._fd, data) :]
        self._closed = True
        with contextlib.suppress(OSError):
            assert self._proc.stdin is not None
            self._proc.stdin.close()
        try:
            self._proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait(timeout=5.0)
        if self._proc.stdout is not None:
            self._proc.stdout.close()


# --- the server process -------------------------------------------------------------------------------------
def _read_exact(stream: BinaryIO, n: int) -> bytes | None:
    buf = b""
    while len(buf) < n:
        chunk = stream.read(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return buf


def serve(stream: BinaryIO, host: str, port: int, name: str) -> int:
    """Serve the records read from ``stream`` until it ends; prints ``ready PORT`` (or ``error: ...``)."""
    try:
        import foxglove
    except ImportError:
        print(f"error: {missing_extra('live', '--live')}", flush=True)
        return 2
    context = foxglove.Context()
    try:
        server = foxglove.start_server(name=name, host=host, port=port, context=context)
    except Exception as exc:  # the SDK raises its own error type for a port in use
        print(f"error: cannot serve the live view on {host}:{port}: {exc}", flush=True)
        return 2
    print(f"ready {server.port}", flush=True)
    channels: dict[int, Any] = {}
    try:
        while (head := _read_exact(stream, _HEAD.size)) is not None:
            kind, channel_id, log_time_ns, length = _HEAD.unpack(head)
            payload = _read_exact(stream, length)
            if payload is None:
                break
            if kind == _CHANNEL:
                topic, schema_name, schema = payload.split(b"\0", 2)
                channels[channel_id] = foxglove.Channel(
                    topic.decode(),
                    schema=foxglove.Schema(name=schema_name.decode(), encoding="jsonschema", data=schema),
                    message_encoding="json",
                    context=context,
                )
            elif (channel := channels.get(channel_id)) is not None:
                channel.log(payload, log_time=log_time_ns)
    finally:
        server.stop()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tiltlink.log.live", description="the live view's server process")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT)
    ap.add_argument("--name", default="tiltlink")
    args = ap.parse_args(argv)
    with contextlib.suppress(OSError):
        os.nice(SERVER_NICE)
    return serve(sys.stdin.buffer, args.host, args.port, args.name)


__all__ = ["DEFAULT_PORT", "LIVE_HZ", "LiveServer", "LiveUnavailable", "serve"]

if __name__ == "__main__":
    sys.exit(main())
