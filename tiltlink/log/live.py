"""The live view: the recorder's channels served while flying with the Foxglove WebSocket protocol
(``foxglove-sdk``), so Foxglove / Lichtblick connect to ``ws://127.0.0.1:8765`` during the flight.

`LiveServer` is a `tiltlink.log.recorder.MessageMirror`: the Recorder hands it each channel as it is registered
and each message already JSON-encoded for the MCAP file, so the live view costs the control thread a compare
and at most one queue ``put`` per message (no second encoding, no socket). Each channel is served at up to
``max_hz`` (default `LIVE_HZ`, 50 Hz: a screen shows no more; ``/events`` is never thinned): at 1 kHz x 16
channels a subscribed viewer made the SDK send ~9000 WebSocket frames a second, and that work, on a 2-core
machine, took the CPU the control loop needed (``bench.closed_loop --live``: set-point latency p99 up from
~0.2-0.6 ms to 1.2-2.7 ms). The MCAP file has every message. A server thread drains the queue every ``DRAIN_S`` and
logs the messages on foxglove-sdk channels (same topics, schemas and log times as the file); the SDK's own
threads (Rust) do the WebSocket work and drop the oldest messages of a client that cannot keep up. The drain
yields the interpreter every ``DRAIN_BATCH`` messages, so the control thread never waits long for it.

``foxglove`` is imported only when a LiveServer is made (``pip install foxglove-sdk``).
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any

DEFAULT_PORT = 8765
#: [Hz] the most messages a second the live view serves per channel
LIVE_HZ = 50.0
#: channels served whole, however fast (sparse, and every message matters)
UNTHINNED = frozenset({"/events"})
#: [s] how often the server thread hands queued messages to the SDK
DRAIN_S = 0.02
#: messages handed over between two yields of the interpreter to the control thread
DRAIN_BATCH = 32


class LiveUnavailable(RuntimeError):
    """foxglove-sdk is not installed, or the server could not start (port in use)."""


class LiveServer:
    """A Foxglove WebSocket server fed from a queue, for ``Recorder(mirror=...)``.

    ``port`` 0 picks a free port (see ``port`` after start); ``max_hz`` per channel (0: every message).
    ``close()`` stops the thread and the server.
    """

    def __init__(
        self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, name: str = "tiltlink", max_hz: float = LIVE_HZ
    ) -> None:
        try:
            import foxglove
        except ImportError as exc:
            raise LiveUnavailable("--live needs foxglove-sdk: pip install foxglove-sdk") from exc
        self._fox: Any = foxglove
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port, context=self._context)
        except Exception as exc:  # the SDK raises its own error type for a port in use
            raise LiveUnavailable(f"cannot serve the live view on {host}:{port}: {exc}") from exc
        self.host = host
        self.port: int = int(self._server.port)
        self.sent = 0  # messages handed to the SDK
        self._interval_ns = int(1e9 / max_hz) if max_hz > 0 else 0
        self._slots: dict[int, list[int]] = {}  # channel id -> [log time of the last message served, interval]
        self._queue: queue.SimpleQueue[tuple[Any, ...] | None] = queue.SimpleQueue()
        self._channels: dict[int, Any] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="tiltlink-live", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    # --- MessageMirror (control thread: queue only) ----------------------------------------------------------
    def add_channel(self, channel_id: int, topic: str, schema_name: str, schema: bytes) -> None:
        self._slots[channel_id] = [-(2**62), 0 if topic in UNTHINNED else self._interval_ns]
        self._queue.put((channel_id, topic, schema_name, schema))

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes) -> None:
        slot = self._slots[channel_id]
        since = log_time_ns - slot[0]
        if 0 <= since < slot[1]:  # thinned to max_hz (a clock that went back restarts it)
            return
        slot[0] = log_time_ns
        self._queue.put((channel_id, log_time_ns, data))

    # --- server thread ---------------------------------------------------------------------------------------
    def _run(self) -> None:
        get = self._queue.get_nowait
        while True:
            n = 0
            try:
                while True:
                    item = get()
                    if item is None:
                        return
                    self._hand_over(item)
                    n += 1
                    if n % DRAIN_BATCH == 0:
                        time.sleep(0)  # let the control thread run
            except queue.Empty:
                pass
            if self._stop.wait(DRAIN_S) and self._queue.empty():
                return

    def _hand_over(self, item: tuple[Any, ...]) -> None:
        if len(item) == 3:
            channel_id, log_time_ns, data = item
            channel = self._channels.get(channel_id)
            if channel is not None:
                channel.log(data, log_time=log_time_ns)
                self.sent += 1
            return
        channel_id, topic, schema_name, schema = item
        fox = self._fox
        self._channels[channel_id] = fox.Channel(
            topic,
            schema=fox.Schema(name=schema_name, encoding="jsonschema", data=schema),
            message_encoding="json",
            context=self._context,
        )

    def close(self) -> None:
        """Hand over what is queued, then stop the thread and the server. Idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._queue.put(None)
        self._thread.join(timeout=5.0)
        self._server.stop()


__all__ = ["DEFAULT_PORT", "LIVE_HZ", "LiveServer", "LiveUnavailable"]
