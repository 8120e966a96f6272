"""Read a tiltlink MCAP log, tolerating truncation and damage.

The file is read record by record from the start (no summary or index needed), so a log cut short by
``kill -9`` or a power loss, or damaged in the middle, is read up to the last intact record; `LogFile.warning`
then says what was recovered. Only what the file itself says is used: channels, schemas and metadata records.
Message payloads are decoded (JSON) lazily, per topic.

Two ways in: `read_log` keeps every message in memory (replay, export, repair, tests); `open_log` streams:
it returns the `LogFile` (header fields filled as reading goes on, no message kept) and an iterator over
``(topic, log_time [ns], payload, sequence)`` in file order, reading the file a record at a time, so memory
does not grow with the file (`tiltlink review` uses it).
"""

from __future__ import annotations

import json
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Metadata, Schema

try:  # optional accelerator (about 5x faster); same values
    from orjson import loads
except ImportError:  # pragma: no cover - depends on the environment
    loads = json.loads
_loads = loads

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")


class Frame(NamedTuple):
    """One recorded link frame: its position in the file (0, 1, ...), log time [ns] and decoded message."""

    order: int
    t_ns: int
    msg: dict[str, Any]


class LogError(Exception):
    """The file cannot be read as an MCAP log at all (missing, empty, not MCAP)."""


@dataclass(frozen=True)
class ChannelInfo:
    """A channel as declared in the file."""

    id: int
    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: dict[str, Any] | None  # parsed JSON schema, when the schema encoding is jsonschema
    schema_data: bytes = b""  # the schema exactly as stored


@dataclass
class LogFile:
    """Everything recovered from one MCAP file.

    ``raw[topic]`` holds (log_time [ns], payload bytes, sequence) in file order. ``complete`` is True when the
    footer was reached; otherwise ``damage`` says where and why reading stopped.
    """

    path: Path
    size: int
    library: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    raw: dict[str, list[tuple[int, bytes, int]]] = field(default_factory=dict)
    order: dict[str, list[int]] = field(default_factory=dict)  # position of each message in the file (0, 1, ...)
    complete: bool = False
    bytes_read: int = 0
    damage: str | None = None
    chunks: int = 0
    chunk_messages: int = 0  # messages seen so far (file order counter)
    first_ns: dict[str, int] = field(default_factory=dict)  # log time [ns] of each topic's first message
    last_ns: dict[str, int] = field(default_factory=dict)  # ... and of its last one (file order)
    _decoded: dict[str, list[dict[str, Any]]] = field(default_factory=dict, repr=False)
    _frames: dict[str, list[Frame]] = field(default_factory=dict, repr=False)

    @property
    def message_count(self) -> int:
        """Number of messages recovered (also while streaming, when ``raw`` stays empty)."""
        return self.chunk_messages

    def counts(self) -> dict[str, int]:
        """Messages per topic."""
        return {topic: len(self.raw.get(topic, ())) for topic in self.channels}

    def times(self, topic: str) -> list[int]:
        """Log times [ns] of the messages on ``topic``."""
        return [t for t, _, _ in self.raw.get(topic, ())]

    def messages(self, topic: str) -> list[dict[str, Any]]:
        """Decoded messages on ``topic`` (empty list when absent); cached."""
        if topic not in self._decoded:
            loads = _loads
            self._decoded[topic] = [loads(data) for _, data, _ in self.raw.get(topic, ())]
        return self._decoded[topic]

    def wire_topics(self, protocol: str, direction: str) -> list[str]:
        """The topics that hold one link's frames in one direction: ``/<protocol>/<direction>/<name>``, one per
        message type, and ``/<protocol>/<direction>`` itself in logs written before that layout."""
        prefix = f"/{protocol}/{direction}"
        return [t for t in self.channels if t == prefix or t.startswith(prefix + "/")]

    def frames(self, protocol: str, direction: str) -> list[Frame]:
        """Every recorded frame of one link (``mavlink``, ``zenoh``) and direction (``in``, ``out``), over all
        its topics (either layout), in file order; cached."""
        key = f"{protocol}/{direction}"
        if key not in self._frames:
            merged = [
                Frame(order, raw[0], msg)
                for topic in self.wire_topics(protocol, direction)
                for order, raw, msg in zip(self.order[topic], self.raw[topic], self.messages(topic), strict=True)
            ]
            merged.sort(key=lambda f: f.order)
            self._frames[key] = merged
        return self._frames[key]

    @property
    def time_range_ns(self) -> tuple[int, int] | None:
        """(first, last) log time [ns] over all messages, or None when there are none."""
        if not self.first_ns:
            return None
        return min(self.first_ns.values()), max(self.last_ns.values())

    @property
    def tiltlink_metadata(self) -> dict[str, str]:
        """The ``tiltlink`` metadata record (empty when missing)."""
        return self.metadata.get("tiltlink", {})

    @property
    def warning(self) -> str | None:
        """Human-readable account of what was lost, or None for a complete file."""
        if self.complete:
            return None
        span = self.time_range_ns
        covered = f"{(span[1] - span[0]) * 1e-9:.3f} s" if span else "no time"
        pct = 100.0 * self.bytes_read / self.size if self.size else 0.0
        return (
            f"{self.path}: {self.damage or 'incomplete file'}; recovered {self.message_count} messages in "
            f"{self.chunks} chunks ({covered}), {self.bytes_read} of {self.size} bytes ({pct:.1f} %)"
        )


Record = tuple[str, int, bytes, int]  # topic, log time [ns], payload, sequence


def _message(log: LogFile, topic: str, log_time: int) -> None:
    """Count one message of ``topic`` (file order, time span)."""
    log.chunk_messages += 1
    if topic not in log.first_ns:
        log.first_ns[topic] = log_time
    log.last_ns[topic] = log_time


def _chunk_records(log: LogFile, data: bytes, schemas: dict[int, tuple[str, str, bytes]], out: list[Record]) -> None:
    """Append the messages held in one decompressed chunk to ``out`` (its schemas and channels are added to
    ``log``); those before a damaged record stay in ``out``."""
    by_id = {c.id: c.topic for c in log.channels.values()}
    off, end = 0, len(data)
    head, mhead = _RECORD_HEAD, _MESSAGE_HEAD
    while off + 9 <= end:
        opcode, length = head.unpack_from(data, off)
        body = off + 9
        if body + length > end:
            raise ValueError("record overruns its chunk")
        if opcode == Opcode.MESSAGE:
            cid, seq, log_time, _ = mhead.unpack_from(data, body)
            topic = by_id.get(cid)
            if topic is not None:
                out.append((topic, log_time, data[body + 22 : body + length], seq))
        elif opcode == Opcode.SCHEMA:
            _add_schema(data[body : body + length], schemas)
        elif opcode == Opcode.CHANNEL:
            _add_channel(log, data[body : body + length], schemas)
            by_id = {c.id: c.topic for c in log.channels.values()}
        off = body + length


def _stream(content: bytes) -> ReadDataStream:
    return ReadDataStream(BytesIO(content))


def _add_schema(content: bytes, schemas: dict[int, tuple[str, str, bytes]]) -> None:
    s = Schema.read(_stream(content))
    schemas[s.id] = (s.name, s.encoding, s.data)


def _add_channel(log: LogFile, content: bytes, schemas: dict[int, tuple[str, str, bytes]]) -> None:
    c = Channel.read(_stream(content))
    name, enc, sdata = schemas.get(c.schema_id, ("", "", b""))
    parsed: dict[str, Any] | None = None
    if enc == "jsonschema":
        try:
            parsed = json.loads(sdata)
        except ValueError:
            parsed = None
    if c.topic not in log.channels:
        log.channels[c.topic] = ChannelInfo(c.id, c.topic, c.message_encoding, name, enc, parsed, bytes(sdata))
        log.raw.setdefault(c.topic, [])
        log.order.setdefault(c.topic, [])


def open_log(path: str | Path) -> tuple[LogFile, Iterator[Record]]:
    """Open ``path`` for one streaming pass: the `LogFile` (no messages kept in it; its header fields,
    ``complete``, ``damage`` and counts are filled as the iterator goes on, final once it is exhausted) and
    the iterator over ``(topic, log_time [ns], payload, sequence)`` in file order, up to the end of the file
    or its first damaged record. Memory: one chunk at a time.

    Raises:
        LogError: the file is missing, empty or does not start with the MCAP magic (at once, not while
            iterating).
    """
    path = Path(path)
    try:
        f = path.open("rb")  # closed when the iterator ends (or is collected)
    except OSError as exc:
        raise LogError(f"cannot read {path}: {exc.strerror or exc}") from exc
    size = os.fstat(f.fileno()).st_size
    log = LogFile(path=path, size=size)
    if f.read(len(MAGIC)) != MAGIC:
        f.close()
        raise LogError(f"{path} is not an MCAP file (missing magic bytes)")
    log.bytes_read = len(MAGIC)
    return log, _records(log, f)


def _records(log: LogFile, f: BinaryIO) -> Iterator[Record]:
    schemas: dict[int, tuple[str, str, bytes]] = {}
    size = log.size
    off = len(MAGIC)
    dctx = zstandard.ZstdDecompressor()
    with f:
        while True:
            if off == size:
                log.damage = "file ends without a footer (recording not closed: killed or power loss?)"
                return
            if off + 9 > size:
                log.damage = f"truncated record header at byte {off}"
                return
            opcode, length = _RECORD_HEAD.unpack(f.read(9))
            body = off + 9
            if body + length > size:
                log.damage = f"truncated {_opname(opcode)} record at byte {off}"
                return
            content = f.read(length)
            records: list[Record] = []
            try:
                if opcode == Opcode.CHUNK:
                    chunk = Chunk.read(_stream(content))
                    if chunk.compression == "zstd":
                        raw = dctx.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
                    elif chunk.compression == "":
                        raw = chunk.data
                    else:
                        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
                    if chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc:
                        raise ValueError("chunk CRC mismatch")
                    _chunk_records(log, raw, schemas, records)
                    log.chunks += 1
                elif opcode == Opcode.SCHEMA:
                    _add_schema(content, schemas)
                elif opcode == Opcode.CHANNEL:
                    _add_channel(log, content, schemas)
                elif opcode == Opcode.METADATA:
                    m = Metadata.read(_stream(content))
                    log.metadata[m.name] = dict(m.metadata)
                elif opcode == Opcode.HEADER:
                    s = _stream(content)
                    s.read_prefixed_string()
                    log.library = s.read_prefixed_string()
                elif opcode == Opcode.MESSAGE:  # unchunked file
                    cid, seq, log_time, _ = _MESSAGE_HEAD.unpack_from(content, 0)
                    topic = next((c.topic for c in log.channels.values() if c.id == cid), None)
                    if topic is not None:
                        records = [(topic, log_time, content[22:], seq)]
                elif opcode == Opcode.FOOTER:
                    log.complete = True
                    log.bytes_read = body + length
                    return
            except Exception as exc:  # damaged content: keep what came before
                log.damage = f"damaged {_opname(opcode)} record at byte {off} ({exc})"
                for rec in records:  # a chunk's messages before its damaged record
                    _message(log, rec[0], rec[1])
                    yield rec
                return
            off = body + length
            log.bytes_read = off
            for rec in records:
                _message(log, rec[0], rec[1])
                yield rec


def read_log(path: str | Path) -> LogFile:
    """Read ``path`` up to its end or its first damaged record, keeping every message (``raw``, ``order``).

    Raises:
        LogError: the file is missing, empty or does not start with the MCAP magic.
    """
    log, records = open_log(path)
    raw, order = log.raw, log.order
    for topic, log_time, data, seq in records:
        raw[topic].append((log_time, data, seq))
        order[topic].append(log.chunk_messages - 1)
    return log


def _opname(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f"unknown (opcode {opcode:#x})"
