"""A lean chunked MCAP writer for the 1 kHz recording path, built on the ``mcap`` library's record types.

Why not ``mcap.writer.Writer``: its per-message path (a Message dataclass, statistics, a record builder doing
one small write per field) costs about 3-6 us per message in CPython; at 9+ messages per 1 ms cycle that
alone is 3-5 % of the cycle. Here a message is one ``struct.pack`` appended to a ``bytearray`` plus one index
entry (about 1 us). Everything that is not a chunked message (header, schemas, channels, metadata, chunks,
message indexes, chunk indexes, statistics, summary offsets, footer) is written with ``mcap.records`` and
laid out as the MCAP specification and ``mcap.writer.Writer`` do, so every MCAP reader (the ``mcap`` library's
seeking and streaming readers, Foxglove Studio, PlotJuggler) reads the file.

Compression off the control thread: with ``background=True`` (the default) closing a chunk only hands the
chunk's bytes to a worker thread, which compresses (zstd releases the GIL, so this runs on another core),
writes and flushes it; file writes all happen on that thread, in submission order. `finish` drains it.

Layout: magic, Header, Schema and Channel records (outside chunks, before any message, so a truncated file
still declares them), Metadata, then Chunk + MessageIndex groups; at `finish`: DataEnd, the summary (schemas,
channels, statistics, chunk indexes, metadata indexes), summary offsets, Footer, magic.

Bounded memory: the summary's chunk indexes (one per chunk, which Foxglove needs for seeking; about 200
bytes each as a record with the tiltlink channels; 12-14 chunks per second of a 250 Hz flight, 40 at 1 kHz)
are not kept as Python objects (about 1 KB each: ~40 MB per hour at 250 Hz) but serialized, as each chunk is
written, into a `tiltlink.log.spool.Spool`: up to ``spool_memory`` bytes in memory, the rest in an unlinked
temporary file (in ``spool_dir``, the log's directory when the recorder opens it), copied into the summary at
`finish`. A
message index is written after its chunk and dropped. What still grows in memory: nothing per chunk or
message.
"""

from __future__ import annotations

import os
import queue
import struct
import threading
import zlib
from collections.abc import Callable, Sequence
from typing import BinaryIO

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from tiltlink.log.spool import Spool

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_START = struct.Struct("<BQHI")  # the head's opcode, record length, channel id, sequence
_MESSAGE_TIMES = struct.Struct("<QQ")  # the head's log time, publish time (packed once per batch)
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel id, entries byte length
_OP_MESSAGE = int(Opcode.MESSAGE)


class ChunkedWriter:
    """Write an MCAP file: JSON-agnostic, messages grouped in zstd chunks of about ``chunk_size`` bytes.

    Args:
        stream: a binary file object opened for writing at offset 0.
        chunk_size: uncompressed bytes after which a chunk is closed [bytes].
        zstd_level: zstd compression level; 1 compresses a flight log as well as zstd's default 3 (ratio 9.2
            against 9.1) in three quarters of the CPU.
        background: compress and write chunks on a worker thread (all file writes then happen there).
        spool_memory: chunk-index bytes kept in memory before they go to a temporary file [bytes].
        spool_dir: the temporary file's directory (None: the system's temporary directory).
    """

    def __init__(
        self,
        stream: BinaryIO,
        chunk_size: int = 64 * 1024,
        zstd_level: int = 1,
        background: bool = True,
        spool_memory: int = 256 * 1024,
        spool_dir: str | os.PathLike[str] | None = None,
    ) -> None:
        self._f = stream
        self._pos = 0
        self._chunk_size = chunk_size
        self._zstd = zstandard.ZstdCompressor(level=zstd_level)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._chunk = bytearray()
        #: per channel id (position 0 unused): flat [log_time, offset, ...] of this chunk
        self._index: list[list[int]] = [[]]
        self._chunk_start = 0
        self._chunk_end = 0
        self._chunk_messages = 0
        self._counts: list[int] = [0]  # messages so far per channel id (position 0 unused)
        self._message_count = 0
        self._start_time = 0
        self._end_time = 0
        self._chunk_indexes = Spool(spool_memory, spool_dir)  # serialized ChunkIndex records
        self._chunk_count = 0
        self._metadata_indexes: list[MetadataIndex] = []
        self._error: BaseException | None = None
        self._jobs: queue.SimpleQueue[Callable[[], None] | None] | None = None
        self._worker: threading.Thread | None = None
        if background:
            self._jobs = queue.SimpleQueue()
            self._worker = threading.Thread(target=self._run, name="tiltlink-mcap-writer", daemon=True)
            self._worker.start()

    # --- low level -----------------------------------------------------------------------------------------
    def _run(self) -> None:
        assert self._jobs is not None
        while True:
            job = self._jobs.get()
            if job is None:
                return
            try:
                job()
            except BaseException as exc:  # keep it for the caller; later jobs are dropped
                self._error = exc
                return

    def _submit(self, job: Callable[[], None]) -> None:
        """Run ``job`` (a file write) on the worker, in order; or now without one."""
        if self._error is not None:
            raise OSError(f"MCAP writer failed: {self._error}") from self._error
        if self._jobs is None:
            job()
        else:
            self._jobs.put(job)

    def _drain(self) -> None:
        """Wait until every submitted job ran and stop the worker."""
        if self._worker is not None and self._jobs is not None:
            self._jobs.put(None)
            self._worker.join()
            self._worker = None
            self._jobs = None
        if self._error is not None:
            raise OSError(f"MCAP writer failed: {self._error}") from self._error

    def _write(self, data: bytes | bytearray | memoryview) -> None:
        self._f.write(data)
        self._pos += len(data)

    def _record(self, record: object) -> None:
        """Write one mcap.records record at top level (on the worker when there is one)."""
        builder = RecordBuilder()
        record.write(builder)  # type: ignore[attr-defined]
        data = builder.end()
        self._submit(lambda: self._write(data))

    # --- public API ----------------------------------------------------------------------------------------
    def start(self, profile: str = "", library: str = "") -> None:
        """Magic and Header record."""
        self._submit(lambda: self._write(MAGIC))
        self._record(Header(profile=profile, library=library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record; return its id (1, 2, ...)."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._record(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        """Write a Channel record; return its id (1, 2, ...)."""
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={},
        )
        self._channels.append(channel)
        self._counts.append(0)
        self._index.append([])
        self._record(channel)
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a Metadata record (and remember its index). Closes the chunk in progress first."""
        self.finalize_chunk()
        builder = RecordBuilder()
        Metadata(name=name, metadata=data).write(builder)
        raw = builder.end()

        def job() -> None:
            self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(raw), name=name))
            self._write(raw)

        self._submit(job)

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        """Append one message to the chunk in progress [times in ns] with its own ``sequence`` (a copy of another
        file's messages); closes the chunk when it is full. A recorder uses `add` and `add_batch`."""
        chunk = self._chunk
        self._index[channel_id] += (log_time, len(chunk))
        chunk += _MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        chunk += data
        self._counts[channel_id] += 1
        self._extend_range(log_time, 1)

    def add(self, channel_id: int, log_time: int, data: bytes) -> None:
        """Append one message (publish time = log time [ns]); its sequence is its number on its channel in this
        file (1, 2, ...), so a reader sees a gap as a lost message."""
        chunk, counts = self._chunk, self._counts
        n = counts[channel_id] + 1
        counts[channel_id] = n
        self._index[channel_id] += (log_time, len(chunk))
        chunk += _MESSAGE_HEAD.pack(_OP_MESSAGE, 22 + len(data), channel_id, n, log_time, log_time)
        chunk += data
        self._extend_range(log_time, 1)

    def add_batch(self, log_time: int, channel_ids: Sequence[int], datas: Sequence[bytes]) -> None:
        """`add` for messages of one log time [ns]: ``datas[k]`` on channel ``channel_ids[k]`` (a control
        cycle's messages in one call: the times packed once, one range update and one fullness check for all)."""
        chunk, counts, index, start = self._chunk, self._counts, self._index, _MESSAGE_START.pack
        times = _MESSAGE_TIMES.pack(log_time, log_time)
        for cid, data in zip(channel_ids, datas, strict=True):
            n = counts[cid] + 1
            counts[cid] = n
            index[cid] += (log_time, len(chunk))
            chunk += start(_OP_MESSAGE, 22 + len(data), cid, n)
            chunk += times
            chunk += data
        self._extend_range(log_time, len(datas))

    def add_timed(self, channel_ids: Sequence[int], log_times: Sequence[int], datas: Sequence[bytes]) -> None:
        """`add` for messages of their own log times [ns] (a drain of the link's frames in one call):
        ``datas[k]`` on channel ``channel_ids[k]`` at ``log_times[k]``."""
        chunk, counts, index, pack = self._chunk, self._counts, self._index, _MESSAGE_HEAD.pack
        for cid, log_time, data in zip(channel_ids, log_times, datas, strict=True):
            n = counts[cid] + 1
            counts[cid] = n
            index[cid] += (log_time, len(chunk))
            chunk += pack(_OP_MESSAGE, 22 + len(data), cid, n, log_time, log_time)
            chunk += data
        if not datas:
            return
        first, last = min(log_times), max(log_times)
        if self._chunk_messages:
            self._chunk_start = min(self._chunk_start, first)
            self._chunk_end = max(self._chunk_end, last)
        else:
            self._chunk_start, self._chunk_end = first, last
        self._chunk_messages += len(datas)
        if len(chunk) >= self._chunk_size:
            self.finalize_chunk()

    def _extend_range(self, log_time: int, added: int) -> None:
        """Count ``added`` messages at ``log_time`` [ns] into the chunk's time range; close a full chunk."""
        if self._chunk_messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            elif log_time > self._chunk_end:
                self._chunk_end = log_time
        else:
            self._chunk_start = self._chunk_end = log_time
        self._chunk_messages += added
        if len(self._chunk) >= self._chunk_size:
            self.finalize_chunk()

    def finalize_chunk(self) -> None:
        """Close the chunk in progress (nothing when it is empty): hand it to the worker, or write it now."""
        if not self._chunk_messages:
            return
        raw, start, end = self._chunk, self._chunk_start, self._chunk_end
        index = self._index
        self._chunk = bytearray()
        self._index = [[] for _ in index]
        if self._message_count:
            self._start_time = min(self._start_time, start)
            self._end_time = max(self._end_time, end)
        else:
            self._start_time, self._end_time = start, end
        self._message_count += self._chunk_messages
        self._chunk_messages = 0
        self._submit(lambda: self._write_chunk(raw, start, end, index))

    def _write_chunk(self, raw: bytearray, start: int, end: int, index: dict[int, list[int]]) -> None:
        """Compress and write one chunk and its message indexes; flush the file object."""
        compressed = self._zstd.compress(raw)
        chunk = Chunk(
            message_start_time=start,
            message_end_time=end,
            uncompressed_size=len(raw),
            uncompressed_crc=zlib.crc32(raw),
            compression="zstd",
            data=compressed,
        )
        builder = RecordBuilder()
        chunk.write(builder)
        chunk_bytes = builder.end()
        chunk_offset = self._pos
        offsets: dict[int, int] = {}
        parts: list[bytes] = []
        at = chunk_offset + len(chunk_bytes)
        for cid, flat in enumerate(index):
            n = len(flat) // 2
            if not n:
                continue
            record = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 16 * n, cid, 16 * n) + struct.pack(f"<{2 * n}Q", *flat)
            offsets[cid] = at
            at += len(record)
            parts.append(record)
        index_bytes = b"".join(parts)
        self._write(chunk_bytes)
        self._write(index_bytes)
        builder = RecordBuilder()
        ChunkIndex(
            message_start_time=start,
            message_end_time=end,
            chunk_start_offset=chunk_offset,
            chunk_length=len(chunk_bytes),
            message_index_offsets=offsets,
            message_index_length=len(index_bytes),
            compression="zstd",
            compressed_size=len(compressed),
            uncompressed_size=len(raw),
        ).write(builder)
        self._chunk_indexes.write(builder.end())
        self._chunk_count += 1
        if self._jobs is not None:
            self._f.flush()

    def flush(self) -> None:
        """Close the chunk in progress and flush the file object to the OS (no fsync); with a worker this
        is queued behind the chunk and returns at once."""
        self.finalize_chunk()
        self._submit(self._f.flush)

    def summary_bytes_in_memory(self) -> int:
        """Bytes of the summary's chunk indexes held in memory so far [bytes] (bounded by ``spool_memory``)."""
        return self._chunk_indexes.in_memory()

    def finish(self) -> None:
        """Write the last chunk, DataEnd, the summary section, the footer and the closing magic."""
        self.finalize_chunk()
        self._drain()
        self._record(DataEnd(data_section_crc=0))
        summary_start = self._pos
        groups: list[SummaryOffset] = []
        crc = 0

        def emit(data: bytes) -> None:
            nonlocal crc
            crc = zlib.crc32(data, crc)
            self._write(data)

        def group(opcode: Opcode, records: list) -> None:  # type: ignore[type-arg]
            builder = RecordBuilder()
            for r in records:
                r.write(builder)
            data = builder.end()
            groups.append(SummaryOffset(group_opcode=opcode, group_start=self._pos, group_length=len(data)))
            emit(data)

        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        stats = Statistics(
            message_count=self._message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=self._chunk_count,
            message_start_time=self._start_time,
            message_end_time=self._end_time,
            channel_message_counts={cid: n for cid, n in enumerate(self._counts) if n},
        )
        group(Opcode.STATISTICS, [stats])
        groups.append(
            SummaryOffset(group_opcode=Opcode.CHUNK_INDEX, group_start=self._pos, group_length=self._chunk_indexes.size)
        )
        for block in self._chunk_indexes.chunks():
            emit(block)
        self._chunk_indexes.close()
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = self._pos
        builder = RecordBuilder()
        for g in groups:
            g.write(builder)
        emit(builder.end())
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc))
        self._write(MAGIC)
        self._f.flush()
