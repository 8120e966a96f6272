"""Flight recorder: every control cycle to an MCAP file that Foxglove Studio, PlotJuggler and `tiltlink review`
can open.

Format: MCAP (``mcap`` records, written by `tiltlink.log.writer`), JSON message encoding, one JSON Schema
per channel (see `tiltlink.log.schemas`), zstd-compressed chunks, publish_time = log_time [ns]. A metadata record
named ``tiltlink`` holds the version, command line, vehicle config and gains (`tiltlink.log.metadata`). What a
control cycle writes is `tiltlink.log.cycle.record_cycle`; `Recorder` implements
`tiltlink.log.protocol.FlightRecorder`.

Durability: chunks are kept small (``chunk_size`` bytes uncompressed) and the writer is flushed to the OS at
least every ``flush_interval_s`` seconds (by the logging call itself, or by `tiltlink.log.durability.FlushKeeper`
when the loop is idle), so after ``kill -9`` at most that much is missing; the keeper fsyncs the file about once
a second, so a power cut loses at most about one second more. The reader
(`tiltlink.log.read`) needs no summary or index, so such a file is read up to its last complete chunk.
`close` (or leaving the ``with`` block, including on KeyboardInterrupt / SystemExit) writes the summary and
footer. A Recorder installs no signal handler: so that ``kill PID`` finishes the file too, the application
makes SIGTERM raise SystemExit (``tiltlink.app.signals.exit_on_sigterm``), which unwinds the ``with`` block.

Cost: one JSON encode (``orjson`` when installed, else the standard library; both write floats that read
back bit for bit) and one ``struct.pack`` per message; see ``python -m bench.recorder``. A control cycle's
messages are encoded one by one and written together (``ChunkedWriter.add_messages``: one lock, one flush
check), about 4 us of a cycle's 35-40 us less than one write each. Encoding stays on the control thread, after
the set point is out: on another Python thread it would cost the same CPU under the same GIL, and the
interpreter's 5 ms switch interval would let that thread hold the GIL past the next deadline.
"""

from __future__ import annotations

import base64
import os
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from tiltlink import __version__
from tiltlink.log.cycle import CycleRecord, record_cycle
from tiltlink.log.durability import FlushKeeper
from tiltlink.log.encode import encode_slow, make_encoder, metadata_strings, stamp
from tiltlink.log.metadata import METADATA_NAME
from tiltlink.log.protocol import MessageMirror, WireRecord
from tiltlink.log.schemas import LOG_LEVELS, TOPICS, Schema, schema_bytes
from tiltlink.log.trail import ReferenceTrail
from tiltlink.log.wire_schema import WIRE_DIRECTIONS, WIRE_PROTOCOLS, frame_schema, wire_channel
from tiltlink.log.writer import ChunkedWriter

if TYPE_CHECKING:
    from mcap.writer import Writer as McapWriter

PROFILE = ""  # no ROS profile: plain JSON channels
LIBRARY = f"tiltlink {__version__}"

Vec = Sequence[float]


class Recorder:
    """Write a tiltlink flight log (MCAP).

    Args:
        path: output file; parent directories are created.
        metadata: the ``tiltlink`` metadata record (values converted to str; dicts/lists as JSON).
        chunk_size: uncompressed chunk size [bytes]; small chunks keep each zstd compression short.
        flush_interval_s: the writer is flushed to the OS at least this often [s].
        fsync_interval_s: a background thread fsyncs the file this often [s]; 0 disables it.
        clock_origin_ns: log time [ns] of flight-clock zero; link frames get ``t = (t_ns - origin) / 1e9``
            [s]. Settable later as the attribute ``clock_origin_ns``.
        encoder: "auto" (orjson when installed, else json), "json" or "orjson".
        writer: "lean" (`tiltlink.log.writer.ChunkedWriter`, chunks compressed off the control thread, the
            summary's chunk indexes spooled to an unlinked temporary file in the log's directory: memory stays
            flat however long the flight) or "mcap" (``mcap.writer.Writer``, about 2-3 us more per message,
            compression inline, its chunk indexes kept in memory: about 1 KB per chunk, ~40 MB per hour at
            250 Hz).
        mirror: also hand every channel and encoded message to this (the live view), closed with the
            recorder; None: file only.
    """

    enabled = True

    def __init__(
        self,
        path: str | os.PathLike[str],
        metadata: dict[str, Any],
        *,
        chunk_size: int = 64 * 1024,
        flush_interval_s: float = 0.5,
        fsync_interval_s: float = 1.0,
        clock_origin_ns: int = 0,
        encoder: str = "auto",
        writer: str = "lean",
        mirror: MessageMirror | None = None,
    ) -> None:
        if writer not in ("lean", "mcap"):
            raise ValueError(f"writer must be 'lean' or 'mcap', got {writer!r}")
        self.encoder, self._encode = make_encoder(encoder)
        self.clock_origin_ns = int(clock_origin_ns)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # closed in close()
        self._writer: ChunkedWriter | McapWriter
        if writer == "lean":
            self._writer = ChunkedWriter(self._file, chunk_size=chunk_size, spool_dir=self.path.parent)
        else:  # the mcap library's own Writer: same file format, slower per message
            from mcap.writer import CompressionType, Writer

            self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._lock = threading.Lock()
        self._mirror = mirror
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._batch: list[tuple[int, int, bytes, int]] | None = None  # a cycle's messages while it is recorded
        self._schema_ids: dict[tuple[str, bytes], int] = {}
        #: direction -> protocol -> message name -> channel id; channels are registered at a type's first frame
        self._wire: dict[str, dict[str, dict[str, int]]] = {d: {p: {} for p in WIRE_PROTOCOLS} for d in WIRE_DIRECTIONS}
        for topic, schema in TOPICS.items():
            self._register(topic, schema)
        self._cid_tf = self._channels["/tf"]
        self._cid_setpoint = self._channels["/setpoint"]
        self._cid_path = self._channels["/reference/path"]
        self._trail = ReferenceTrail()
        meta = metadata_strings(metadata)
        meta.setdefault("version", __version__)
        self._writer.add_metadata(METADATA_NAME, meta)
        self._writer.flush()  # header, schemas, channels and metadata reach the file at once
        self.messages = 0
        self.error: BaseException | None = None  # set when a write failed and recording stopped
        self._dirty = False
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._last_flush_ns = time.monotonic_ns()
        self._closed = False  # True: messages are no longer accepted
        self._finished = False  # close() ran
        self._keeper = FlushKeeper(self._flush_if_stale, self._file.fileno(), flush_interval_s, fsync_interval_s)
        self._keeper.start()

    # --- channels ------------------------------------------------------------------------------------------
    def _register(self, topic: str, schema: Schema) -> int:
        """Register ``topic`` with ``schema`` (a schema record is shared by channels with the same one)."""
        name, data = str(schema["title"]), schema_bytes(schema)
        with self._lock:
            sid = self._schema_ids.get((name, data))
            if sid is None:
                sid = self._schema_ids[(name, data)] = self._writer.register_schema(name, "jsonschema", data)
            cid = self._writer.register_channel(topic, "json", sid)
        self._channels[topic] = cid
        self._seq[cid] = 0
        if self._mirror is not None:
            self._mirror.add_channel(cid, topic, name, data)
        return cid

    def _wire_channel(self, direction: str, record: WireRecord) -> int:
        """The channel of a message type seen for the first time (ValueError: unknown direction/protocol)."""
        topic = wire_channel(record.protocol, direction, record.name)
        cid = self._channels.get(topic)  # two names that map to one topic share it
        if cid is None:
            schema = frame_schema(record.protocol, record.name, record.fields, record.field_types)
            cid = self._register(topic, schema)
        self._wire[direction][record.protocol][record.name] = cid
        return cid

    # --- writing -------------------------------------------------------------------------------------------
    def _write_cid(self, cid: int, t_ns: int, msg: dict[str, Any]) -> None:
        try:
            data = self._encode(msg)
        except (ValueError, TypeError):  # NaN / Infinity (stored as null), bytes, numpy scalars, ...
            data = encode_slow(msg)
        seq = self._seq[cid] + 1
        self._seq[cid] = seq
        if self._mirror is not None:
            self._mirror.add_message(cid, t_ns, data)
        batch = self._batch
        if batch is not None:
            batch.append((cid, t_ns, data, seq))
            return
        with self._lock:
            try:
                self._writer.add_message(cid, t_ns, data, t_ns, seq)
                self._dirty = True
                self.messages += 1
                if time.monotonic_ns() - self._last_flush_ns >= self._flush_interval_ns:
                    self._flush_locked()
            except OSError as exc:  # disk full, file gone: stop recording, keep flying
                self._fail(exc)

    def _commit(self, batch: list[tuple[int, int, bytes, int]]) -> None:
        """Write the messages one control cycle encoded (``cycle``): one lock and one flush check for all."""
        if not batch:
            return
        with self._lock:
            try:
                writer = self._writer
                if isinstance(writer, ChunkedWriter):
                    writer.add_messages(batch)
                else:  # the mcap library's Writer
                    for cid, t_ns, data, seq in batch:
                        writer.add_message(cid, t_ns, data, t_ns, seq)
                self._dirty = True
                self.messages += len(batch)
                if time.monotonic_ns() - self._last_flush_ns >= self._flush_interval_ns:
                    self._flush_locked()
            except OSError as exc:
                self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        """Stop recording after a write error; the flight goes on. ``self.error`` keeps the reason."""
        if self.error is None:
            self.error = exc
            print(f"tiltlink: recording stopped: {exc} ({self.path})", file=sys.stderr, flush=True)
        self._closed = True

    def log(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        """Record ``msg`` on ``topic`` (one of `tiltlink.log.schemas.TOPICS`) at log time ``t_ns`` [ns]."""
        if self._closed:
            return
        cid = self._channels.get(topic)
        if cid is None or topic not in TOPICS:
            raise ValueError(f"unknown topic {topic!r}; expected one of {sorted(TOPICS)}")
        self._write_cid(cid, t_ns, msg)

    def log_wire(self, direction: str, t_ns: int, record: WireRecord, t_flight_ns: int | None = None) -> None:
        """Record one raw link frame on ``/<protocol>/<direction>/<name>`` at log time ``t_ns`` [ns]; its ``t``
        is ``t_flight_ns`` [ns] when given, else ``t_ns - clock_origin_ns``. ``direction`` is ``"in"``
        (received) or ``"out"`` (sent). ValueError for an unknown direction or protocol."""
        if self._closed:
            return
        protocol, msgid, name, sysid, compid, raw, fields, _ = record
        try:
            cid = self._wire[direction][protocol][name]
        except KeyError:
            cid = self._wire_channel(direction, record)
        self._write_cid(
            cid,
            t_ns,
            {
                "t": (t_ns - self.clock_origin_ns if t_flight_ns is None else t_flight_ns) * 1e-9,
                "msgid": msgid,
                "name": name,
                "sysid": sysid,
                "compid": compid,
                "raw": base64.b64encode(raw).decode("ascii"),
                "fields": fields,
            },
        )

    def event(self, t_ns: int, level: str, text: str) -> None:
        """Record an event (connect, arm, mode change, failsafe, STATUSTEXT, warning) as foxglove.Log.

        ``level`` is DEBUG, INFO, WARN, ERROR or FATAL.
        """
        if self._closed:
            return
        try:
            lvl = LOG_LEVELS[level.upper()]
        except KeyError:
            raise ValueError(f"unknown log level {level!r}; expected one of {sorted(LOG_LEVELS)}") from None
        self._write_cid(
            self._channels["/events"],
            t_ns,
            {"timestamp": stamp(t_ns), "level": lvl, "message": str(text), "name": "tiltlink", "file": "", "line": 0},
        )
        if lvl >= LOG_LEVELS["WARN"]:
            self.flush()  # warnings and failsafes reach the disk at once

    def cycle(self, cycle: CycleRecord) -> None:
        """Record one control cycle (see `tiltlink.log.cycle.record_cycle`)."""
        if self._closed:
            return
        self._batch = batch = []  # its messages are written together (`_commit`)
        try:
            record_cycle(self, cycle)
        finally:
            self._batch = None
            self._commit(batch)

    def pose(self, t_ns: int, p: Vec, q: Vec, q_d: Vec, p_ref: Vec | None = None) -> None:
        """Record the vehicle pose as /tf (world -> base_link), where it should be as /setpoint (the reference
        position ``p_ref``, else ``p``, with the desired attitude), and now and then the trail of those set
        points as /reference/path (`tiltlink.log.trail`).

        ``p``, ``p_ref`` positions [m] (NWU), ``q`` and ``q_d`` quaternions (w, x, y, z) body -> world.
        """
        if self._closed:
            return
        ts = stamp(t_ns)
        self._write_cid(
            self._cid_tf,
            t_ns,
            {
                "timestamp": ts,
                "parent_frame_id": "world",
                "child_frame_id": "base_link",
                "translation": {"x": p[0], "y": p[1], "z": p[2]},
                "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]},
            },
        )
        r = p if p_ref is None else p_ref
        pose = {
            "position": {"x": r[0], "y": r[1], "z": r[2]},
            "orientation": {"x": q_d[1], "y": q_d[2], "z": q_d[3], "w": q_d[0]},
        }
        self._write_cid(self._cid_setpoint, t_ns, {"timestamp": ts, "frame_id": "world", "pose": pose})
        trail = self._trail.add(t_ns, pose)
        if trail is not None:
            self._write_cid(self._cid_path, t_ns, {"timestamp": ts, "frame_id": "world", "poses": trail})

    # --- durability ----------------------------------------------------------------------------------------
    def _flush_locked(self) -> None:
        self._writer.flush()  # finishes the chunk and flushes the file object
        self._dirty = False
        self._last_flush_ns = time.monotonic_ns()

    def _flush_if_stale(self) -> None:
        with self._lock:
            if (
                not self._closed
                and self._dirty
                and time.monotonic_ns() - self._last_flush_ns >= self._flush_interval_ns
            ):
                self._flush_locked()

    def metadata(self, name: str, data: dict[str, Any]) -> None:
        """A further metadata record ``name`` (values converted as for the ``tiltlink`` record), e.g. what the
        autopilot's parameters were (``tiltlink.px4``)."""
        with self._lock:
            if not self._closed:
                try:
                    self._writer.add_metadata(name, metadata_strings(data))
                except OSError as exc:
                    self._fail(exc)

    def flush(self) -> None:
        """Finish the chunk in progress and hand everything to the OS (not fsync)."""
        with self._lock:
            if not self._closed:
                try:
                    self._flush_locked()
                except OSError as exc:
                    self._fail(exc)

    def close(self) -> None:
        """Write the summary and footer and close the file. Idempotent. After a write error the file is only
        closed (it is then read up to its last complete chunk)."""
        if self._finished:
            return
        self._finished = True
        self._keeper.stop()
        with self._lock:
            self._closed = True
        try:
            if self.error is None:
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
        except OSError as exc:
            self._fail(exc)
        finally:
            try:
                self._file.close()
            except OSError as exc:
                self._fail(exc)
            if self._mirror is not None:
                self._mirror.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "_finished", True) and not sys.is_finalizing():
            try:
                self.close()
            except Exception:
                pass
