"""The lean MCAP writer's summary in bounded memory: chunk indexes spooled to a temporary file give the same
file byte for byte, read by the mcap library (summary, CRCs, seeking by time) and by tiltlink's reader."""

from __future__ import annotations

import io
import json
import tempfile
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log import CycleRecord
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.log.writer import ChunkedWriter

MESSAGES = 3000


def write_log(stream: io.BufferedIOBase, spool_memory: int, spool_dir: Path, background: bool) -> list[int]:
    """MESSAGES messages on two channels in ~1 KB chunks, one flush every 100; the spool's in-memory bytes
    after every message."""
    w = ChunkedWriter(stream, chunk_size=1024, background=background, spool_memory=spool_memory,
                      spool_dir=spool_dir)  # fmt: skip
    w.start(profile="", library="test")
    sid = w.register_schema("S", "jsonschema", b'{"type": "object"}')
    cids = [w.register_channel(f"/c{k}", "json", sid) for k in range(2)]
    w.add_metadata("tiltlink", {"k": "v"})
    held = []
    for i in range(MESSAGES):
        w.add_message(cids[i % 2], 1_000_000 * i, json.dumps({"i": i}).encode(), 1_000_000 * i, i // 2 + 1)
        if i % 100 == 99:
            w.flush()
        held.append(w.summary_bytes_in_memory())
    w.finish()
    return held


@pytest.mark.parametrize("background", [True, False])
def test_spooled_chunk_indexes_give_the_same_file_and_bounded_memory(
    tmp_path: Path, background: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    spool_dir = tmp_path / "spool"
    spool_dir.mkdir()
    opened: list[str | None] = []
    real = tempfile.TemporaryFile

    def temporary_file(*args, **kwargs):  # type: ignore[no-untyped-def]
        opened.append(str(kwargs.get("dir")))
        return real(*args, **kwargs)

    monkeypatch.setattr(tempfile, "TemporaryFile", temporary_file)
    in_memory, spooled = io.BytesIO(), io.BytesIO()
    write_log(in_memory, 1 << 30, spool_dir, background)  # everything in memory (the old behaviour)
    held = write_log(spooled, 500, spool_dir, background)  # ~2 chunk index records, then the file
    assert spooled.getvalue() == in_memory.getvalue()
    assert opened == [str(spool_dir)]  # rolled over to one temporary file there, only in the second run
    assert max(held) <= 500  # never more held in memory
    assert list(spool_dir.iterdir()) == []  # the temporary file was unlinked
    spooled.seek(0)
    records = list(
        StreamReader(spooled, validate_crcs=True, emit_chunks=True).records
    )  # summary CRC checked at the footer
    chunks = sum(type(r).__name__ == "Chunk" for r in records)
    assert type(records[-1]).__name__ == "Footer" and chunks > 100
    spooled.seek(0)
    reader = make_reader(spooled, validate_crcs=True)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count == chunks
    assert summary.statistics.message_count == MESSAGES
    # seeking by time goes through the chunk indexes: the messages of one window, exactly
    window = [json.loads(m.data)["i"] for _, _, m in reader.iter_messages(starting_at=1_000_000_000,
                                                                            ending_before=1_200_000_000)]  # fmt: skip
    assert window == list(range(1000, 1200))
    assert len(list(reader.iter_metadata())) == 1


def test_a_long_recording_holds_no_more_summary_than_the_spool(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A Recorder flushed every cycle (a chunk per cycle): the spool goes to the log's directory, stays within
    its memory bound and the log reads back through both readers."""
    path = tmp_path / "logs" / "long.mcap"
    opened: list[str | None] = []
    real = tempfile.TemporaryFile

    def temporary_file(*args, **kwargs):  # type: ignore[no-untyped-def]
        opened.append(str(kwargs.get("dir")))
        return real(*args, **kwargs)

    monkeypatch.setattr(tempfile, "TemporaryFile", temporary_file)
    with Recorder(path, demo_metadata()) as rec:
        assert isinstance(rec._writer, ChunkedWriter)
        held = []

        class Flushing:
            enabled = True

            def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
                return getattr(rec, name)

            def cycle(self, cycle: CycleRecord) -> None:
                rec.cycle(cycle)
                rec.flush()
                held.append(rec._writer.summary_bytes_in_memory())

        demo_flight(Flushing(), cycles=3000)  # type: ignore[arg-type]
    assert max(held) <= 256 * 1024 and opened == [str(path.parent)]
    assert sorted(p.name for p in path.parent.iterdir()) == ["long.mcap"]
    with path.open("rb") as f:
        summary = make_reader(f, validate_crcs=True).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 3000
    log = read_log(path)
    assert log.complete and log.counts()["/tf"] == 3000
