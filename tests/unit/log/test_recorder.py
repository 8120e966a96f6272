"""Recorder: schemas validate every message, a demo flight reads back with the expected channels and counts,
the file is standard MCAP, and kill -9 / SIGTERM / Ctrl-C leave a readable file."""

from __future__ import annotations

import base64
import json
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

from tests.harness.paths import ROOT
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.link.mavlink.vehicle import wire_record
from tiltlink.log import FlightRecorder, NullRecorder, WireRecord
from tiltlink.log.metadata import default_log_path
from tiltlink.log.read import LogError, read_log
from tiltlink.log.recorder import TRAIL_PUBLISH_NS, Recorder
from tiltlink.log.schemas import FRAME_TRANSFORM, LOG, POSE_IN_FRAME, TOPICS
from tiltlink.wire.mavlink import mavlink

CYCLES = 600


def validate(instance: object, schema: dict | jsonschema.Draft202012Validator) -> list[str]:
    """The violations of ``schema`` (JSON Schema draft 2020-12, checked by the jsonschema package) by
    ``instance``; empty when it is valid."""
    v = schema if isinstance(schema, jsonschema.Draft202012Validator) else jsonschema.Draft202012Validator(schema)
    return [f"$/{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in v.iter_errors(instance)]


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


def test_schemas_validate_every_recorded_message(demo_log: tuple[Path, dict]) -> None:
    path, _ = demo_log
    log = read_log(path)
    checked = 0
    for topic, channel in log.channels.items():
        assert channel.encoding == "json" and channel.schema_encoding == "jsonschema"
        assert channel.schema is not None and channel.schema_name == channel.schema["title"]
        validator = jsonschema.Draft202012Validator(channel.schema)
        for msg in log.messages(topic):
            errors = validate(msg, validator)
            assert not errors, (topic, errors[:3])
            checked += 1
    assert checked == log.message_count > 10 * CYCLES
    schema = log.channels["/mavlink/in/ATTITUDE_QUATERNION"].schema
    assert schema is not None and schema["title"] == "mavlink.ATTITUDE_QUATERNION"
    fields = schema["properties"]["fields"]["properties"]  # pymavlink's field list, with the declared types
    assert list(fields) == [
        "time_boot_ms",
        "q1",
        "q2",
        "q3",
        "q4",
        "rollspeed",
        "pitchspeed",
        "yawspeed",
        "repr_offset_q",
    ]
    assert fields["time_boot_ms"] == {"type": "integer"} and fields["q1"] == {"type": "number"}
    assert fields["repr_offset_q"] == {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4}
    assert log.channels["/tf"].schema_name == "foxglove.FrameTransform"
    assert log.channels["/setpoint"].schema_name == "foxglove.PoseInFrame"
    assert log.channels["/events"].schema_name == "foxglove.Log"


def test_schemas_are_valid_json_schemas() -> None:
    for topic, schema in TOPICS.items():
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema", topic
        jsonschema.Draft202012Validator.check_schema(schema)


def test_validator_rejects_what_the_schemas_forbid() -> None:
    good = {"t": 0.0, "p": [0, 0, 0], "v": [0, 0, 0], "q": [1, 0, 0, 0], "w": [0, 0, 0]}
    assert validate(good, TOPICS["/tiltlink/state"]) == []
    assert validate({**good, "q": [1, 0, 0]}, TOPICS["/tiltlink/state"])  # wrong length
    assert validate({**good, "t": None}, TOPICS["/tiltlink/state"])  # null where a number is due
    assert validate({k: v for k, v in good.items() if k != "w"}, TOPICS["/tiltlink/state"])  # missing
    log = {"timestamp": {"sec": 1, "nsec": 2}, "level": 2, "message": "x", "name": "n", "file": "", "line": 0}
    assert validate(log, LOG) == []
    assert validate({**log, "level": 7}, LOG)  # not a LogLevel
    assert validate({**log, "timestamp": {"sec": 1, "nsec": 10**9}}, LOG)
    ft = {
        "timestamp": {"sec": 0, "nsec": 0},
        "parent_frame_id": "world",
        "child_frame_id": "base_link",
        "translation": {"x": 0, "y": 0, "z": 0},
        "rotation": {"x": 0, "y": 0, "z": 0, "w": 1},
    }
    assert validate(ft, FRAME_TRANSFORM) == []
    assert validate({**ft, "rotation": {"x": 0, "y": 0, "z": 0}}, FRAME_TRANSFORM)
    assert validate({"timestamp": ft["timestamp"], "frame_id": "world"}, POSE_IN_FRAME)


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


def test_pose_and_events_use_foxglove_layouts(tmp_path: Path) -> None:
    path = tmp_path / "pose.mcap"
    with Recorder(path, {"scenario": "unit"}) as rec:
        rec.pose(1_500_000_000, (1.0, 2.0, 3.0), (0.5, 0.5, 0.5, 0.5), (1.0, 0.0, 0.0, 0.0))
        rec.event(2_000_000_001, "WARN", "offboard lost")
    log = read_log(path)
    (tf,) = log.messages("/tf")
    assert tf["timestamp"] == {"sec": 1, "nsec": 500_000_000}
    assert (tf["parent_frame_id"], tf["child_frame_id"]) == ("world", "base_link")
    assert tf["translation"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    assert tf["rotation"] == {"x": 0.5, "y": 0.5, "z": 0.5, "w": 0.5}  # (w, x, y, z) -> {x, y, z, w}
    (sp,) = log.messages("/setpoint")
    assert sp["frame_id"] == "world" and sp["pose"]["orientation"]["w"] == 1.0
    (ev,) = log.messages("/events")
    assert ev["level"] == 3 and ev["message"] == "offboard lost"
    assert ev["timestamp"] == {"sec": 2, "nsec": 1}


def test_non_finite_values_are_written_as_null_and_floats_exactly(tmp_path: Path) -> None:
    path = tmp_path / "nan.mcap"
    x = 0.1 + 0.2
    for encoder in ("json", "auto"):
        with Recorder(path, {}, encoder=encoder) as rec:
            rec.log(
                "/tiltlink/errors",
                0,
                {"t": x, "red_deg": float("nan"), "yaw_deg": 1e-300, "pos": [0, 0, 0], "pos_norm": float("inf")},
            )
            rec.log(
                "/tiltlink/state",
                0,
                {
                    "t": np.float64(x),
                    "p": np.array([1.0, 2.0, x]),
                    "v": [0, 0, 0],
                    "q": (1.0, 0.0, 0.0, 0.0),
                    "w": np.array([np.nan, 0.0, 0.0]),
                },
            )
        log = read_log(path)
        (m,) = log.messages("/tiltlink/errors")
        assert m["t"] == x and m["yaw_deg"] == 1e-300  # bit for bit
        assert m["red_deg"] is None and m["pos_norm"] is None
        (s,) = log.messages("/tiltlink/state")  # numpy values are written as plain JSON numbers
        assert s["t"] == x and s["p"] == [1.0, 2.0, x] and s["w"] == [None, 0.0, 0.0]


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


def test_truncated_and_damaged_files_read_up_to_the_damage(demo_log: tuple[Path, dict], tmp_path: Path) -> None:
    path, _ = demo_log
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


_CHILD = textwrap.dedent(
    """
    import sys, time
    from tiltlink.app.signals import exit_on_sigterm
    from tiltlink.log.recorder import Recorder
    path, mode = sys.argv[1], sys.argv[2]
    exit_on_sigterm()  # as the application does at start-up: kill PID unwinds the with block
    with Recorder(path, {"scenario": "kill-test"}) as rec:
        k = 0
        while True:
            t = k * 1_000_000
            rec.log("/tiltlink/timing", t, {"t": k * 1e-3, "period_s": 1e-3, "compute_s": 1e-4,
                                            "telemetry_age_s": 0.0, "late": False})
            k += 1
            if mode == "idle" and k == 500:
                print("written", flush=True)
                while True:
                    time.sleep(0.05)
            if k == 300 and mode != "idle":
                print("running", flush=True)
            time.sleep(0.0005)
    """
)


def _spawn(path: Path, mode: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(path), mode], stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT
    )


def _stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=10)


@pytest.mark.e2e
def test_kill_9_mid_flight_leaves_a_readable_file(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = _spawn(path, "flying")
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "running"
        time.sleep(1.2)  # let it fly past at least one flush interval
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        _stop(proc)
    log = read_log(path)
    assert not log.complete and log.warning is not None
    ts = [m["t"] for m in log.messages("/tiltlink/timing")]
    assert len(ts) >= 300 and ts == [k * 1e-3 for k in range(len(ts))]  # nothing lost before the tail
    from tiltlink.review.report import main as review_main

    assert review_main([str(path), "--json"]) == 0


@pytest.mark.e2e
def test_idle_writer_reaches_the_disk_without_close(tmp_path: Path) -> None:
    """Messages logged before the loop goes quiet reach the file (the background keeper flushes them)."""
    path = tmp_path / "idle.mcap"
    proc = _spawn(path, "idle")
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "written"
        deadline = time.monotonic() + 10.0
        n = 0
        while time.monotonic() < deadline:
            n = read_log(path).counts().get("/tiltlink/timing", 0)
            if n == 500:
                break
            time.sleep(0.1)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        _stop(proc)
    assert n == 500
    log = read_log(path)
    assert log.counts()["/tiltlink/timing"] == 500 and not log.complete


@pytest.mark.e2e
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sigterm_and_ctrl_c_finish_the_file(tmp_path: Path, sig: signal.Signals) -> None:
    path = tmp_path / f"sig{int(sig)}.mcap"
    proc = _spawn(path, "flying")
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "running"
        proc.send_signal(sig)
        rc = proc.wait(timeout=10)
    finally:
        _stop(proc)
    assert rc != 0  # exited by the signal, but through the with block
    log = read_log(path)
    assert log.complete and log.warning is None
    assert log.counts()["/tiltlink/timing"] >= 300


@pytest.mark.e2e
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_real_bridge_leaves_a_log_that_reviews_and_replays(tmp_path: Path, sig: signal.Signals) -> None:
    """End to end: `tiltlink run` against the built-in SITL, killed mid-flight (SIGKILL: the log is read up to
    its last chunk; SIGTERM: the Recorder turns it into SystemExit and the file is finished)."""
    import re
    import threading

    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    config = str(ROOT / "configs" / "hummingbird.toml")
    sim = subprocess.Popen(
        [sys.executable, "-m", "sitl", "sim", "--config", config, "--port", "0", "--rate", "1000", "--max-wall", "60"],
        cwd=ROOT,
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    bridge: subprocess.Popen[str] | None = None
    path = tmp_path / "bridge.mcap"
    errors = (tmp_path / "bridge.err").open("w")
    port: list[int] = []
    ready = threading.Event()

    def read_sim() -> None:
        assert sim.stderr is not None
        for line in sim.stderr:
            m = re.search(r"(?:listening on|bound to|port)[^0-9]*(?:[\d.]+:)?(\d{2,5})", line)
            if m and not port:
                port.append(int(m.group(1)))
                ready.set()
        ready.set()

    threading.Thread(target=read_sim, daemon=True).start()
    try:
        assert ready.wait(15.0) and port, "the SITL did not report its port"
        bridge = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "tiltlink.app.cli",
                "run",
                "--output",
                "motors",
                "--connect",
                f"tcp:127.0.0.1:{port[0]}",
                "--config",
                config,
                "--scenario",
                "step",
                "--record",
                str(path),
                "--peer-timeout",
                "10",  # a loaded CI machine must not turn into a lost peer
                "--heartbeat-timeout",
                "20",
                "-q",
            ],
            cwd=ROOT,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=errors,
        )
        deadline = time.monotonic() + 30.0
        n = 0
        while time.monotonic() < deadline and bridge.poll() is None:
            time.sleep(0.2)
            if path.exists() and path.stat().st_size > 8:
                n = read_log(path).counts().get("/tiltlink/control", 0)
                if n >= 2500:
                    break
        if n < 2500:
            errors.flush()
            tail = (tmp_path / "bridge.err").read_text()[-800:]
            pytest.fail(f"bridge recorded only {n} control cycles (rc={bridge.poll()}):\n{tail}")
        os.kill(bridge.pid, sig)
        rc = bridge.wait(timeout=10)
        # SIGKILL cannot be caught; SIGTERM lands, disarms and exits 130 like Ctrl-C (see test_bridge_cli)
        assert rc == (-signal.SIGKILL if sig == signal.SIGKILL else 130), (tmp_path / "bridge.err").read_text()[-800:]
    finally:
        for proc in (bridge, sim):
            if proc is not None and proc.poll() is None:
                proc.kill()
            if proc is not None:
                proc.wait(timeout=10)
        errors.close()
    log = read_log(path)
    if sig == signal.SIGKILL:
        assert not log.complete and log.warning is not None
    else:
        assert log.complete and log.warning is None
    assert log.counts()["/tiltlink/control"] >= n
    from tiltlink.review.replay import main as replay_main
    from tiltlink.review.report import main as review_main

    assert review_main([str(path), "--json"]) == 0
    assert replay_main([str(path)]) == 0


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


@settings(max_examples=40, deadline=None)
@given(
    xs=st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=13, max_size=13),
    encoder=st.sampled_from(["json", "auto"]),
)
def test_every_finite_float_reads_back_bit_for_bit(
    tmp_path_factory: pytest.TempPathFactory, xs: list[float], encoder: str
) -> None:
    """Replay depends on it: what the recorder writes is exactly what the controller saw."""
    path = tmp_path_factory.mktemp("floats") / "f.mcap"
    msg = {"t": xs[0], "p": xs[1:4], "v": xs[4:7], "q": xs[7:11], "w": [xs[11], xs[12], -0.0]}
    with Recorder(path, {}, encoder=encoder) as rec:
        rec.log("/tiltlink/state", 1, msg)
    (back,) = read_log(path).messages("/tiltlink/state")
    for key in ("p", "v", "q", "w"):
        assert [struct.pack("<d", x) for x in back[key]] == [struct.pack("<d", x) for x in msg[key]]
    assert struct.pack("<d", back["t"]) == struct.pack("<d", xs[0])
