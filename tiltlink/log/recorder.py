"""Flight recorder: every control cycle to an MCAP file that Foxglove Studio, PlotJuggler and `tiltlink review`
can open.

Format: MCAP (``mcap`` records, written by `tiltlink.log.writer`), JSON message encoding, one JSON Schema
per channel (see `tiltlink.log.schemas`), zstd-compressed chunks, publish_time = log_time [ns]. A metadata record
named ``tiltlink`` holds the version, command line, vehicle config and gains (`tiltlink.log.metadata`). What a
control cycle writes is `tiltlink.log.cycle.cycle_messages` and the pose; `Recorder` implements
`tiltlink.log.protocol.FlightRecorder`.

Durability: a chunk is closed and handed to the OS when it holds ``chunk_size`` bytes, and at the latest every
``flush_interval_s`` seconds (by the logging call itself, or by `tiltlink.log.durability.FlushKeeper` when the
loop is idle), so after ``kill -9`` at most that much is missing; the keeper fsyncs the file about once a
second, so a power cut loses at most about one second more. The reader (`tiltlink.log.read`) needs no summary
or index, so such a file is read up to its last complete chunk.
`close` (or leaving the ``with`` block, including on KeyboardInterrupt / SystemExit) writes the summary and
footer. A Recorder installs no signal handler: so that ``kill PID`` finishes the file too, the application
makes SIGTERM raise SystemExit (``tiltlink.app.signals.exit_on_sigterm``), which unwinds the ``with`` block.

Cost: a control cycle's 7-8 messages are built once (`tiltlink.log.cycle.cycle_messages`), encoded by one
plain ``orjson.dumps`` each (the standard library when orjson is missing; both write floats that read back bit
for bit) and written in one batch (``ChunkedWriter.add_batch``: one lock, one flush check); the set-point pose
is encoded once for /setpoint and the trail. A link's drained frames are written in one batch as well
(`log_frames`, `tiltlink.log.frames`: a frame's envelope between ``t`` and ``raw`` encoded once per type and
sender). About 64 us per 1 kHz cycle of the bridge's whole recording path with 3.3 frames
(``python -m bench.recorder_bridge``, load 5), of which the cycle's messages about 30 and the writer (records,
zstd) about 1 us per message. Encoding stays on the control thread, after the set point is out: on another
Python thread it would cost the same CPU under the same GIL, and the interpreter's 5 ms switch interval would
let that thread hold the GIL past the next deadline.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from tiltlink import __version__
from tiltlink.log.cycle import CYCLE_TOPICS, CycleRecord, cycle_messages
from tiltlink.log.durability import FlushKeeper
from tiltlink.log.encode import make_encoder, metadata_strings, stamp
from tiltlink.log.frames import FrameEncoder
from tiltlink.log.library_writer import LibraryWriter
from tiltlink.log.metadata import METADATA_NAME
from tiltlink.log.protocol import MessageMirror, WireEvent, WireRecord
from tiltlink.log.schemas import LOG_LEVELS, TOPICS, Schema, schema_bytes
from tiltlink.log.trail import ReferenceTrail
from tiltlink.log.wire_schema import frame_schema, wire_channel
from tiltlink.log.writer import ChunkedWriter

PROFILE = ""  # no ROS profile: plain JSON channels
LIBRARY = f"tiltlink {__version__}"

Vec = Sequence[float]


class Recorder:
    """Write a tiltlink flight log (MCAP).

    Args:
        path: output file; parent directories are created.
        metadata: the ``tiltlink`` metadata record (values converted to str; dicts/lists as JSON).
        chunk_size: uncompressed chunk size [bytes]. 1 MB (the ``mcap`` library's default) rather than 64 KB: a
            tenth less recording CPU per cycle (fewer chunk records, compressions and hand-offs to the writer
            thread) and a 9 % smaller file; how much a kill loses is set by ``flush_interval_s`` either way.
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
        chunk_size: int = 1024 * 1024,
        flush_interval_s: float = 0.5,
        fsync_interval_s: float = 1.0,
        clock_origin_ns: int = 0,
        encoder: str = "auto",
        writer: str = "lean",
        mirror: MessageMirror | None = None,
    ) -> None:
        if writer not in ("lean", "mcap"):
            raise ValueError(f"writer must be 'lean' or 'mcap', got {writer!r}")
        self.encoder, self._fast, self._safe = make_encoder(encoder)
        self.clock_origin_ns = int(clock_origin_ns)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # closed in close()
        self._writer: ChunkedWriter | LibraryWriter
        if writer == "lean":
            self._writer = ChunkedWriter(self._file, chunk_size=chunk_size, spool_dir=self.path.parent)
        else:  # the mcap library's own Writer: same file format, slower per message
            self._writer = LibraryWriter(self._file, chunk_size=chunk_size)
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._lock = threading.Lock()
        self._mirror = mirror
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[tuple[str, bytes], int] = {}
        #: link frames' messages; their channels are registered at a type's first frame (`_wire_channel`)
        self._frames = FrameEncoder(self._wire_channel, self._fast, self._safe)
        for topic, schema in TOPICS.items():
            self._register(topic, schema)
        pose_cids = (self._channels["/tf"], self._channels["/setpoint"])
        self._cycle_cids = (*(self._channels[t] for t in CYCLE_TOPICS), *pose_cids)
        self._cycle_cids_path = (*self._cycle_cids, self._channels["/reference/path"])
        self._trail: ReferenceTrail[bytes] = ReferenceTrail()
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
        return cid

    # --- writing -------------------------------------------------------------------------------------------
    def _encode(self, msg: Any) -> bytes:
        try:
            return self._fast(msg)
        except (ValueError, TypeError):  # bytes, numpy values, unknown objects
            return self._safe(msg)

    def _emit(self, cid: int, t_ns: int, data: bytes) -> None:
        """Write one encoded message; a write error stops recording (`_fail`), never the flight."""
        if self._mirror is not None:
            self._mirror.add_message(cid, t_ns, data)
        self._write(1, self._writer.add, cid, t_ns, data)

    def _write(self, n: int, add: Callable[..., None], *args: Any) -> None:
        """``add(*args)`` (a writer method adding ``n`` messages) under the lock, then the flush check; a write
        error (disk full, file gone) stops recording (`_fail`) and the flight goes on."""
        with self._lock:
            try:
                add(*args)
                self._dirty = True
                self.messages += n
                if time.monotonic_ns() - self._last_flush_ns >= self._flush_interval_ns:
                    self._flush_locked()
            except OSError as exc:
                self._fail(exc)

    def _emit_batch(self, t_ns: int, cids: Sequence[int], datas: list[bytes]) -> None:
        """`_emit` for messages of one log time: one lock and one flush check for all."""
        mirror = self._mirror
        if mirror is not None:
            for cid, data in zip(cids, datas, strict=True):
                mirror.add_message(cid, t_ns, data)
        self._write(len(datas), self._writer.add_batch, t_ns, cids, datas)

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
        self._emit(cid, t_ns, self._encode(msg))

    def log_wire(self, direction: str, t_ns: int, record: WireRecord, t_flight_ns: int | None = None) -> None:
        """Record one raw link frame on ``/<protocol>/<direction>/<name>`` at log time ``t_ns`` [ns]; its ``t``
        is ``t_flight_ns`` [ns] when given, else ``t_ns - clock_origin_ns``. ``direction`` is ``"in"``
        (received) or ``"out"`` (sent). ValueError for an unknown direction or protocol. The message:
        `tiltlink.log.frames`."""
        if self._closed:
            return
        t = (t_ns - self.clock_origin_ns if t_flight_ns is None else t_flight_ns) * 1e-9
        cid, data = self._frames.encode(direction, record, t)
        self._emit(cid, t_ns, data)

    def log_frames(
        self, events: Sequence[WireEvent], log_shift_ns: int, flight_shift_ns: int, at_ns: int | None = None
    ) -> None:
        """Record a link's drained frames (``WireEvent``s, their ``t_ns`` on the link's clock [ns]) in one batch:
        each at log time ``t_ns + log_shift_ns`` with ``t`` = ``max(0, t_ns + flight_shift_ns)``, or all at
        ``at_ns`` (log time and ``t``) when given (`tiltlink.log.frames.FrameEncoder.encode_events`)."""
        if self._closed or not events:
            return
        cids, times, datas = self._frames.encode_events(events, log_shift_ns, flight_shift_ns, at_ns)
        mirror = self._mirror
        if mirror is not None:
            for cid, t_ns, data in zip(cids, times, datas, strict=True):
                mirror.add_message(cid, t_ns, data)
        self._write(len(datas), self._writer.add_timed, cids, times, datas)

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
        msg = {"timestamp": stamp(t_ns), "level": lvl, "message": str(text), "name": "tiltlink", "file": "", "line": 0}
        self._emit(self._channels["/events"], t_ns, self._encode(msg))
        if lvl >= LOG_LEVELS["WARN"]:
            self.flush()  # warnings and failsafes reach the disk at once

    def cycle(self, cycle: CycleRecord) -> None:
        """Record one control cycle: `tiltlink.log.cycle.cycle_messages` and the pose (`pose`), written
        together (one lock, one flush check)."""
        if self._closed:
            return
        encode = self._fast
        try:
            datas = [encode(m) for m in cycle_messages(cycle)]
        except (ValueError, TypeError):
            datas = [self._safe(m) for m in cycle_messages(cycle)]
        t_ns, state = cycle.t_ns, cycle.state
        tf, setpoint, path = self._pose_messages(t_ns, state.p, state.q, cycle.out.q_d, cycle.ref.p)
        datas.append(tf)
        datas.append(setpoint)
        if path is None:
            self._emit_batch(t_ns, self._cycle_cids, datas)
        else:
            datas.append(path)
            self._emit_batch(t_ns, self._cycle_cids_path, datas)

    def pose(self, t_ns: int, p: Vec, q: Vec, q_d: Vec, p_ref: Vec | None = None) -> None:
        """Record the vehicle pose as /tf (world -> base_link), where it should be as /setpoint (the reference
        position ``p_ref``, else ``p``, with the desired attitude), and now and then the trail of those set
        points as /reference/path (`tiltlink.log.trail`).

        ``p``, ``p_ref`` positions [m] (NWU), ``q`` and ``q_d`` quaternions (w, x, y, z) body -> world.
        """
        if self._closed:
            return
        tf, setpoint, path = self._pose_messages(t_ns, p, q, q_d, p if p_ref is None else p_ref)
        if path is None:
            self._emit_batch(t_ns, self._cycle_cids[-2:], [tf, setpoint])
        else:
            self._emit_batch(t_ns, self._cycle_cids_path[-3:], [tf, setpoint, path])

    def _pose_messages(self, t_ns: int, p: Vec, q: Vec, q_d: Vec, r: Vec) -> tuple[bytes, bytes, bytes | None]:
        """/tf, /setpoint and /reference/path (None when not due) encoded; the set-point pose is encoded once,
        and the trail keeps its JSON."""
        ts = stamp(t_ns)
        tf = {
            "timestamp": ts,
            "parent_frame_id": "world",
            "child_frame_id": "base_link",
            "translation": {"x": p[0], "y": p[1], "z": p[2]},
            "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]},
        }
        pose = {
            "position": {"x": r[0], "y": r[1], "z": r[2]},
            "orientation": {"x": q_d[1], "y": q_d[2], "z": q_d[3], "w": q_d[0]},
        }
        try:
            tf_data, pose_data = self._fast(tf), self._fast(pose)
        except (ValueError, TypeError):  # numpy values, ...
            tf_data, pose_data = self._safe(tf), self._safe(pose)
        head = b'{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"world","pose' % (ts["sec"], ts["nsec"])
        trail = self._trail.add(t_ns, pose_data)
        path = None if trail is None else b"".join((head, b's":[', b",".join(trail), b"]}"))
        return tf_data, b"".join((head, b'":', pose_data, b"}")), path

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
