"""The live view: the recorder's channels served while flying with the Foxglove WebSocket protocol
(``foxglove-sdk``), so Foxglove connects to ``ws://127.0.0.1:8765`` during the flight.

`LiveServer` is a `tiltlink.log.recorder.MessageMirror`: the Recorder hands it each channel as it is registered
and each message already JSON-encoded for the MCAP file. The WebSocket server runs in its own process
(``python -m tiltlink.log.live``, at a lower CPU priority, started and stopped by its PID): a subscribed
viewer makes the SDK serialize and send thousands of frames a second, and in the bridge's process that work
(its threads, and the interpreter lock a Python thread handing messages to the SDK holds) took the CPU the
control loop needed; ``bench.closed_loop --live`` measured the set-point latency p99 doubling on 2 cores. So
the control thread only writes each message to a pipe (one non-blocking ``os.write``; when the server falls
behind and the pipe is full, messages are dropped and counted, never waited for) and the server process does
the rest. Each channel is served at up to ``max_hz`` (default `LIVE_HZ`, 50 Hz: a screen shows no more;
``/events`` is never thinned); the MCAP file has every message.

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

DEFAULT_PORT = 8765
#: [Hz] the most messages a second the live view serves per channel
LIVE_HZ = 50.0
#: channels served whole, however fast (sparse, and every message matters)
UNTHINNED = frozenset({"/events"})
#: the server process's nice increment: it yields the CPU to the control loop and the simulator
SERVER_NICE = 10
_HEAD = struct.Struct("<BIQI")
_CHANNEL, _MESSAGE = 1, 2
_F_SETPIPE_SZ = 1031  # Linux fcntl: a 1 MiB pipe holds about a second of the thinned stream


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
        self._pending = b""  # the rest of a record the pipe took only part of
        self.sent = 0  # messages written to the server
        self.dropped = 0
        self._interval_ns = int(1e9 / max_hz) if max_hz > 0 else 0
        self._slots: dict[int, list[int]] = {}  # channel id -> [log time of the last message served, interval]
        self._closed = False

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    # --- MessageMirror (control thread) ----------------------------------------------------------------------
    def add_channel(self, channel_id: int, topic: str, schema_name: str, schema: bytes) -> None:
        self._slots[channel_id] = [-(2**62), 0 if topic in UNTHINNED else self._interval_ns]
        payload = b"\0".join((topic.encode(), schema_name.encode(), schema))
        self._send(_HEAD.pack(_CHANNEL, channel_id, 0, len(payload)) + payload, must=True)

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        slot = self._slots[channel_id]
        since = log_time_ns - slot[0]
        if 0 <= since < slot[1]:  # thinned to max_hz (a clock that went back restarts it)
            return
        slot[0] = log_time_ns
        if self._send(_HEAD.pack(_MESSAGE, channel_id, log_time_ns, len(data)) + data, must=not slot[1]):
            self.sent += 1
        else:
            self.dropped += 1

    def _send(self, record: bytes, must: bool) -> bool:
        """Write one record without waiting; False (dropped) when the pipe is full, unless ``must`` (a channel,
        an event: kept in order behind what is pending)."""
        if self._closed:
            return False
        try:
            if self._pending:
                n = os.write(self._fd, self._pending)
                self._pending = self._pending[n:]
            if self._pending:
                if not must:
                    return False
                self._pending += record
                return True
            n = os.write(self._fd, record)
            self._pending = record[n:]
            return True
        except BlockingIOError:
            if must:
                self._pending += record
                return True
            return False
        except OSError:  # the server process is gone: the flight goes on without the live view
            self._closed = True
            return False

    def close(self) -> None:
        """Write what is pending, end the pipe and wait for the server process (by its PID). Idempotent."""
        if self._proc.poll() is None and not self._closed:
            self._closed = True
            with contextlib.suppress(OSError):
                os.set_blocking(self._fd, True)
                if self._pending:
                    os.write(self._fd, self._pending)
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
        print("error: --live needs foxglove-sdk: pip install foxglove-sdk", flush=True)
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
