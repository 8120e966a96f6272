"""`Spool`: append-only bytes, in memory up to a bound and then in an unlinked temporary file (the MCAP writer's
summary chunk indexes, `tiltlink.log.writer`)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from typing import BinaryIO


class Spool:
    """Append-only bytes: the first ``memory`` bytes in memory, then everything in an unlinked temporary file
    in ``directory`` (None: the system's temporary directory). Memory held is at most ``memory`` bytes."""

    def __init__(self, memory: int, directory: str | os.PathLike[str] | None) -> None:
        self._memory = memory
        self._dir = directory
        self._buf = bytearray()
        self._file: BinaryIO | None = None
        self.size = 0  # bytes appended [bytes]

    def write(self, data: bytes) -> None:
        self.size += len(data)
        if self._file is None and len(self._buf) + len(data) <= self._memory:
            self._buf += data
            return
        if self._file is None:
            self._file = tempfile.TemporaryFile(prefix="tiltlink-summary-", dir=self._dir)  # closed in close()
            self._file.write(self._buf)
            self._buf = bytearray()
        self._file.write(data)

    def in_memory(self) -> int:
        """Bytes held in memory (the temporary file's own write buffer not counted: 8 KB at most)."""
        return len(self._buf)

    def chunks(self, block: int = 1 << 20) -> Iterator[bytes]:
        """Everything appended, in order, in blocks of at most ``block`` bytes."""
        if self._file is None:
            yield bytes(self._buf)
            return
        self._file.flush()
        self._file.seek(0)
        while data := self._file.read(block):
            yield data

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        self._buf = bytearray()


__all__ = ["Spool"]
