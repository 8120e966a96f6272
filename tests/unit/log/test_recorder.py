"""Recorder: a demo flight reads back with the expected channels and counts, the file is standard MCAP with zstd
chunks and a summary, bad calls are refused, damaged files read up to the damage, a write error stops recording
and not the flight. The schemas are checked in test_recorder_schemas.py, killed recordings in
tests/e2e/test_recorder_killed.py."""

from __future__ import annotations

import base64
import json
import os
import signal
import struct
import time
from pathlib import Path

import jsonschema
import pytest
import zstandard
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from tests.harness.schema_check import validate
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.link.mavlink.vehicle import wire_record
from tiltlink.log import FlightRecorder, NullRecorder, WireRecord
from tiltlink.log.metadata import default_log_path
from tiltlink.log.read import LogError, read_log
from tiltlink.log.recorder import Recorder
from tiltlink.log.schemas import TOPICS
from tiltlink.log.trail import TRAIL_PUBLISH_NS, ReferenceTrail
from tiltlink.wire.mavlink import mavlink

CYCLES = 600


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    path = tmp_path_factory.mktemp("rec") / "demo.mcap"
    with Recorder(path, demo_metadata()) as rec:
        info = demo_flight(rec, cycles=CYCLES)
    return path, info


def test_demo_reads_back_with_expected_channels_and_counts(demo_log: tuple[Path, dict]) -> None:
    path, info = demo_log
    log = read_log(path)
    assert log.complete and log.warning is None
    frames = {"/mavlink/in/ATTITUDE_QUATERNION", "/mavlink/in/LOCAL_POSITION_NED", "/mavlink/out/HIL_ACTUATOR_CONTROLS"}
    assert set(log.channels) == set(TOPICS) | frames  # one channel per message type that went over the wire
    counts = log.counts()
    trail = -(-CYCLES * 1_000_000 // TRAIL_PUBLISH_NS)  # /reference/path: every TRAIL_PUBLISH_NS of log time
    for topic in log.channels:
        assert counts[topic] == {"/events": info["events"], "/reference/path": trail}.get(topic, CYCLES), topic
    state = log.messages("/tiltlink/state")
    assert [m["t"] for m in state[:3]] == [0.0, 0.001, 0.002]
    meta = log.tiltlink_metadata
    assert meta["scenario"] == "step" and meta["law"] == "tilt" and meta["output"] == "motors"
    assert "[attitude]" in meta["config_toml"] and json.loads(meta["gains"])["attitude"]["kp_xy"] == 3.286
    assert float(meta["u_max"]) == 3.4 and meta["n_rotors"] == "4"
    # the decoded MAVLink frame carries the exact bytes
    frame = log.messages("/mavlink/out/HIL_ACTUATOR_CONTROLS")[5]
    assert frame["name"] == "HIL_ACTUATOR_CONTROLS" and frame["msgid"] == 93
    import base64

    raw = base64.b64decode(frame["raw"])
    parsed = mavlink.MAVLink(None).parse_char(raw)
    assert parsed is not None and parsed.get_type() == "HIL_ACTUATOR_CONTROLS"
    assert list(parsed.controls[:4]) == pytest.approx(frame["fields"]["controls"][:4])


def test_file_is_standard_mcap_with_zstd_chunks_and_summary(demo_log: tuple[Path, dict]) -> None:
    path, info = demo_log
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        trail = -(-CYCLES * 1_000_000 // TRAIL_PUBLISH_NS)
        assert summary.statistics.message_count == 10 * CYCLES + info["events"] + trail
        assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
        by_topic = {c.topic: c.id for c in summary.channels.values()}
        assert summary.statistics.channel_message_counts[by_topic["/tf"]] == CYCLES
        seen = 0
        for schema, _channel, message in reader.iter_messages(topics=["/tiltlink/control"]):
            assert message.publish_time == message.log_time
            assert schema is not None and schema.encoding == "jsonschema"
            seen += 1
        assert seen == CYCLES
        (meta,) = list(reader.iter_metadata())
        assert meta.name == "tiltlink"
    with path.open("rb") as f:  # the streaming reader with CRC checks reaches the footer
        records = list(StreamReader(f, validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"


def test_bad_calls_are_refused(tmp_path: Path) -> None:
    with Recorder(tmp_path / "bad.mcap", {}) as rec:
        with pytest.raises(ValueError, match="unknown topic"):
            rec.log("/nope", 0, {})
        with pytest.raises(ValueError, match="log level"):
            rec.event(0, "LOUD", "x")
        with pytest.raises(ValueError, match="direction"):
            rec.log_wire("sideways", 0, WireRecord("mavlink", 0, "HEARTBEAT", 1, 1, b"", {}))
        with pytest.raises(ValueError, match="unknown wire protocol 'carrier-pigeon'"):
            rec.log_wire("in", 0, WireRecord("carrier-pigeon", 0, "COO", 1, 1, b"", {}))
    rec.log("/tiltlink/timing", 0, {"t": 0.0})  # after close: ignored, no crash
    null = NullRecorder()
    assert not null.enabled and rec.enabled
    null.log("/nope", 0, {})  # the null recorder accepts everything and writes nothing
    null.log_wire("sideways", 0, WireRecord("carrier-pigeon", 0, "", 0, 0, b"", {}))
    with null:
        null.pose(0, (0, 0, 0), (1, 0, 0, 0), (1, 0, 0, 0))
    assert default_log_path("flip", when=0).parent == Path("logs")
    assert default_log_path("path/to/track.csv", when=0).name.startswith("track-")


def test_recorders_implement_the_flight_recorder_protocol(tmp_path: Path) -> None:
    """Recorder, NullRecorder and the experiments' MemoryRecorder: every FlightRecorder member, same parameters."""
    import inspect

    from tiltlink.experiments.through_link import MemoryRecorder

    members = ("event", "cycle", "log_wire", "flush", "metadata", "close", "__enter__", "__exit__")
    with Recorder(tmp_path / "p.mcap", {}) as rec:
        for impl in (rec, NullRecorder(), MemoryRecorder()):
            assert isinstance(impl, FlightRecorder) and isinstance(impl.enabled, bool), type(impl)
            for name in members:
                want = list(inspect.signature(getattr(FlightRecorder, name)).parameters)
                got = list(inspect.signature(getattr(type(impl), name)).parameters)
                assert got == want, (type(impl).__name__, name, got)
    assert [r.enabled for r in (rec, NullRecorder(), MemoryRecorder())] == [True, False, True]
    with pytest.raises(ValueError, match="unknown wire protocol"):
        MemoryRecorder().log_wire("in", 0, WireRecord("carrier-pigeon", 0, "", 0, 0, b"", {}))


def test_log_wire_writes_a_mavlink_frame_as_the_schema_says(tmp_path: Path) -> None:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    msgs = [
        mavlink.MAVLink_attitude_quaternion_message(5, 1, 0, 0, 0, 0.1, -0.2, 0.3, [0, 0, 0, 0]),
        mavlink.MAVLink_heartbeat_message(6, 12, 0, 0, 4, 3),
    ]
    raws = [bytes(m.pack(mav)) for m in msgs]
    path = tmp_path / "wire.mcap"
    with Recorder(path, {}, clock_origin_ns=1000) as rec:
        for k, m in enumerate(msgs):
            rec.log_wire(("in", "out")[k % 2], 5000 + k, wire_record(m))
    log = read_log(path)
    assert [t for t in log.channels if t.startswith("/mavlink/")] == [
        "/mavlink/in/ATTITUDE_QUATERNION",
        "/mavlink/out/HEARTBEAT",
    ]
    (frame,) = log.messages("/mavlink/in/ATTITUDE_QUATERNION")
    assert frame["t"] == 4000 * 1e-9 and frame["name"] == "ATTITUDE_QUATERNION" and frame["msgid"] == 31
    assert base64.b64decode(frame["raw"]) == raws[0]
    assert (frame["sysid"], frame["compid"]) == (1, 1) and "mavpackettype" not in frame["fields"]
    assert list(frame) == ["t", "msgid", "name", "sysid", "compid", "raw", "fields"]


def test_recorder_installs_no_signal_handler(tmp_path: Path) -> None:
    before = signal.getsignal(signal.SIGTERM)
    with Recorder(tmp_path / "a.mcap", {}):
        assert signal.getsignal(signal.SIGTERM) is before
    assert signal.getsignal(signal.SIGTERM) is before


def test_reader_refuses_non_mcap(tmp_path: Path) -> None:
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(LogError, match="not an MCAP"):
        read_log(bad)
    with pytest.raises(LogError, match="cannot read"):
        read_log(tmp_path / "missing.mcap")


def test_truncated_and_damaged_files_read_up_to_the_damage(tmp_path: Path) -> None:
    path = tmp_path / "small-chunks.mcap"
    with Recorder(path, demo_metadata(), chunk_size=64 * 1024) as rec:  # several chunks, one of them damaged
        demo_flight(rec, cycles=CYCLES)
    data = path.read_bytes()
    full = read_log(path).message_count
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    log = read_log(cut)
    assert not log.complete and 0 < log.message_count < full
    assert "truncated" in (log.warning or "") and f"recovered {log.message_count} messages" in (log.warning or "")
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunk = summary.chunk_indexes[len(summary.chunk_indexes) // 3]
    bad = bytearray(data)
    bad[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0xFF  # flip bits inside a chunk
    dmg = tmp_path / "damaged.mcap"
    dmg.write_bytes(bytes(bad))
    log2 = read_log(dmg)
    assert not log2.complete and 0 < log2.message_count < full
    assert "damaged" in (log2.warning or "")
    # what was recovered is intact: every message still validates and times are increasing
    schema = log2.channels["/tiltlink/state"].schema
    assert schema is not None
    ts = [m["t"] for m in log2.messages("/tiltlink/state")]
    validator = jsonschema.Draft202012Validator(schema)
    assert ts == sorted(ts) and all(not validate(m, validator) for m in log2.messages("/tiltlink/state"))


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_write_error_stops_recording_without_stopping_the_flight(capsys: pytest.CaptureFixture[str]) -> None:
    rec = Recorder("/dev/full", {"scenario": "disk-full"}, chunk_size=1024)  # every write fails: ENOSPC
    msg = {"t": 0.0, "period_s": 1e-3, "compute_s": 0.0, "telemetry_age_s": 0.0, "late": False}
    deadline = time.monotonic() + 10.0
    while rec.error is None and time.monotonic() < deadline:  # the caller never sees an exception
        for k in range(100):
            rec.log("/tiltlink/timing", k, msg)
        time.sleep(0.001)  # the writes fail on the writer thread; let it run
    assert isinstance(rec.error, OSError)
    stopped_at = rec.messages
    for k in range(100):
        rec.log("/tiltlink/timing", k, msg)
    assert rec.messages == stopped_at  # no longer accepting messages
    rec.close()
    assert "recording stopped" in capsys.readouterr().err


def test_the_mcap_library_writer_gives_the_same_messages(tmp_path: Path) -> None:
    logs = {}
    for writer in ("lean", "mcap"):
        path = tmp_path / f"{writer}.mcap"
        with Recorder(path, demo_metadata(), writer=writer) as rec:
            demo_flight(rec, cycles=300)
        logs[writer] = read_log(path)
    lean, lib = logs["lean"], logs["mcap"]
    assert lean.complete and lib.complete
    strip = {k: v for k, v in lean.tiltlink_metadata.items() if k != "start_time"}
    assert strip == {k: v for k, v in lib.tiltlink_metadata.items() if k != "start_time"}
    assert set(lean.channels) == set(lib.channels)
    for topic in lean.channels:
        assert [(t, d) for t, d, _ in lean.raw[topic]] == [(t, d) for t, d, _ in lib.raw[topic]], topic
        assert lean.channels[topic].schema_data == lib.channels[topic].schema_data
    with pytest.raises(ValueError, match="writer"):
        Recorder(tmp_path / "x.mcap", {}, writer="fast")


def test_reference_trail_samples_publishes_and_restarts_when_the_log_clock_goes_back() -> None:
    trail = ReferenceTrail(sample_ns=10, publish_ns=30, poses=3)
    assert trail.add(0, {"k": 0}) == [{"k": 0}]  # the first sample is published at once
    assert trail.add(5, {"k": 5}) is None  # within the sample period: not kept
    assert trail.add(10, {"k": 10}) is None  # kept, not yet published
    assert trail.add(20, {"k": 20}) is None
    assert trail.add(30, {"k": 30}) == [{"k": 10}, {"k": 20}, {"k": 30}]  # the newest 3
    assert trail.add(12, {"k": 12}) == [{"k": 12}]  # the clock went back: a new trail, published at once


def message_times(chunk: bytes) -> list[int]:
    """The log times of the Message records in an uncompressed MCAP chunk (opcode 5)."""
    times, at = [], 0
    while at < len(chunk):
        opcode, length = struct.unpack_from("<BQ", chunk, at)
        if opcode == 5:  # channel id u16, sequence u32, log time u64, ...
            times.append(struct.unpack_from("<Q", chunk, at + 9 + 6)[0])
        at += 9 + length
    return times


def test_cycles_written_in_one_batch_each_lose_nothing_and_chunks_cover_their_messages(tmp_path: Path) -> None:
    """``Recorder.cycle`` writes a cycle's messages together (``ChunkedWriter.add_messages``), the link frames
    between cycles one by one; with small chunks of a few cycles each: every message is there, in order, with
    contiguous sequence numbers, and every chunk's time range covers its messages."""
    path = tmp_path / "small-chunks.mcap"
    with Recorder(path, demo_metadata(), chunk_size=4096) as rec:
        info = demo_flight(rec, cycles=300)
        written = rec.messages
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == written
        assert len(summary.chunk_indexes) > 50
        seqs: dict[str, list[int]] = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            seqs.setdefault(channel.topic, []).append(message.sequence)
    assert sum(len(s) for s in seqs.values()) == written
    for topic, s in seqs.items():
        assert s == list(range(1, len(s) + 1)), topic  # none lost, none repeated
    with open(path, "rb") as f:  # each chunk's time range covers the messages in it
        chunk_range = None
        for record in StreamReader(f, emit_chunks=True, validate_crcs=True).records:
            name = type(record).__name__
            if name == "Chunk":
                chunk_range = (record.message_start_time, record.message_end_time)
                for log_time in message_times(zstandard.ZstdDecompressor().decompress(record.data, 1 << 24)):
                    assert chunk_range[0] <= log_time <= chunk_range[1]
    assert chunk_range is not None
    assert len(seqs["/tiltlink/state"]) == len(seqs["/tiltlink/timing"]) == 300
    assert len(seqs["/events"]) == info["events"]
