"""The ``mcap`` library's own ``Writer`` behind the recording interface of `tiltlink.log.writer.ChunkedWriter`
(``Recorder(writer="mcap")``): the same file format, as a cross-check of the lean writer; about 2-3 us more per
message, compression on the calling thread, its chunk indexes kept in memory (about 1 KB per chunk)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import BinaryIO

from mcap.writer import CompressionType, Writer


class LibraryWriter:
    """``mcap.writer.Writer`` with `ChunkedWriter`'s ``add``/``add_batch``: a message's sequence is its number
    on its channel in this file (1, 2, ...), publish time = log time [ns]."""

    def __init__(self, stream: BinaryIO, chunk_size: int) -> None:
        self._writer = Writer(stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._counts: dict[int, int] = {}

    def start(self, profile: str = "", library: str = "") -> None:
        self._writer.start(profile=profile, library=library)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        return self._writer.register_schema(name, encoding, data)

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        cid = self._writer.register_channel(topic, message_encoding, schema_id)
        self._counts[cid] = 0
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, data)

    def add(self, channel_id: int, log_time: int, data: bytes) -> None:
        n = self._counts[channel_id] = self._counts[channel_id] + 1
        self._writer.add_message(channel_id, log_time, data, log_time, n)

    def add_batch(self, log_time: int, channel_ids: Sequence[int], datas: Sequence[bytes]) -> None:
        for cid, data in zip(channel_ids, datas, strict=True):
            self.add(cid, log_time, data)

    def add_timed(self, channel_ids: Sequence[int], log_times: Sequence[int], datas: Sequence[bytes]) -> None:
        for cid, log_time, data in zip(channel_ids, log_times, datas, strict=True):
            self.add(cid, log_time, data)

    def flush(self) -> None:
        self._writer.flush()

    def finish(self) -> None:
        self._writer.finish()


__all__ = ["LibraryWriter"]
