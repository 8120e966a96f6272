"""The ``tiltlink`` command line as users run it: demo, Ctrl-C, and one clear error line per failure."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tests.harness.paths import ROOT
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port

pytestmark = pytest.mark.e2e  # every test runs `tiltlink` (and the SITL) as processes

ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _tiltlink(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "tiltlink.app.cli", *args],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_demo_flies_records_and_summarizes(tmp_path: Path) -> None:
    log = tmp_path / "demo.mcap"
    r = _tiltlink("demo", "--record", str(log), "-q", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["exit_code"] == 0 and summary["log"] == str(log) and summary["recording_error"] is None
    assert summary["max_yaw_err_deg"] > 120 and summary["final_pos_err_m"] < 0.05
    assert summary["control_cycles"] > 10_000  # 1 kHz lockstep over the whole mission
    assert 0 < summary["latency_us_p50"] <= summary["latency_us_p99"]  # measured, and percentiles ordered
    with open(log, "rb") as f:
        reader = make_reader(f)
        topics = {ch.topic for ch in reader.get_summary().channels.values()}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert {"/tiltlink/state", "/tiltlink/control", "/events"} <= topics
    assert any(t.startswith("/mavlink/in/") for t in topics) and any(t.startswith("/mavlink/out/") for t in topics)
    assert meta["tiltlink"]["output"] == "motors" and meta["tiltlink"]["law"] == "tilt"
    assert meta["tiltlink"]["log_time"] == "flight_clock"  # lockstep: log times are the simulated clock


def test_demo_over_zenoh_flies_the_full_controller(tmp_path: Path) -> None:
    """tiltlink demo --link zenoh: the SITL's PX4 Zenoh role, the router in the bridge, actuator_motors."""
    log = tmp_path / "demo-zenoh.mcap"
    r = _tiltlink("demo", "--link", "zenoh", "--record", str(log), "-q", "--json", timeout=120.0)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["exit_code"] == 0 and summary["max_yaw_err_deg"] > 120 and summary["final_pos_err_m"] < 0.05
    assert "--link zenoh" in summary["sitl"] and summary["ignored_messages"] == 0
    with open(log, "rb") as f:
        topics = {ch.topic for ch in make_reader(f).get_summary().channels.values()}
    assert "/zenoh/out/fmu/in/actuator_motors" in topics and "/zenoh/in/fmu/out/vehicle_odometry" in topics


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_a_flight_whose_recording_failed_says_so() -> None:
    """Disk full: the flight goes on (exit 0) and the summary, human and JSON, says the recording failed."""
    r = _tiltlink("demo", "--record", "/dev/full", "--json", "--rate", "250")  # the rate is not the subject
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["exit_code"] == 0 and "No space left" in (summary["recording_error"] or "")
    assert "RECORDING FAILED" in r.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_lands_and_disarms(tmp_path: Path, sig: int) -> None:
    port = free_udp_port()
    ap = SitlProcess(
        [
            "autopilot",
            "--config",
            "configs/hummingbird.toml",
            "--profile",
            "px4-1.14",
            "--port",
            "0",
            "--peer",
            f"127.0.0.1:{port}",
            "--lockstep",
        ]
    )
    try:
        ap.wait_ready()
        p = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "tiltlink.app.cli",
                "run",
                "--output",
                "rates",
                "--connect",
                f"udpin:127.0.0.1:{port}",
                "--scenario",
                "hover",
                "--scenario-option",
                "duration=120",
                "--no-record",
                "--lockstep",
                "--json",
            ],
            cwd=ROOT,
            env=ENV,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert p.stderr is not None
            seen: list[str] = []
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline:
                line = p.stderr.readline()
                seen.append(line)
                if "armed; flying" in line:
                    break
            time.sleep(1.0)
            p.send_signal(sig)
            out, err = p.communicate(timeout=30)
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
        err = "".join(seen) + err
        assert p.returncode == 130, err
        name = "Ctrl-C" if sig == signal.SIGINT else "SIGTERM"
        assert f"{name}: landing" in err and "landed and disarmed" in err and "Traceback" not in err
        assert json.loads(out.strip().splitlines()[-1])["exit_code"] == 130
    finally:
        ap.stop()


def test_no_heartbeat_is_one_clear_error() -> None:
    port = free_udp_port()
    r = _tiltlink("run", "--connect", f"udpin:127.0.0.1:{port}", "--heartbeat-timeout", "0.5", "--no-record")
    assert r.returncode == 3
    errors = [ln for ln in r.stderr.splitlines() if ln.startswith("tiltlink: error:")]
    assert len(errors) == 1 and f"udpin:127.0.0.1:{port}" in errors[0] and "Traceback" not in r.stderr
    # what it waited for was said at once, and no meaningless summary or JSON follows the error
    assert f"waiting for a heartbeat from system 1 on udpin:127.0.0.1:{port} (up to 0.5 s)" in r.stderr
    assert r.stdout.strip() == ""


def test_bad_config_and_bad_url_are_usage_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nmass = -1\n")
    r = _tiltlink("run", "--config", str(bad), "--no-record")
    assert r.returncode == 2 and "tiltlink: error: config" in r.stderr and "Traceback" not in r.stderr
    # a scheme no link speaks (serial: is one now: it would wait for a heartbeat, exit 3)
    r = _tiltlink("run", "--connect", "bogus:/dev/ttyS0", "--no-record", "--heartbeat-timeout", "0.2")
    assert r.returncode == 2 and "connection" in r.stderr and "Traceback" not in r.stderr
    r = _tiltlink("run", "--scenario", "loop-the-loop", "--no-record")
    assert r.returncode == 2 and "scenario" in r.stderr
    r = _tiltlink("run", "--connect", "", "--no-record")  # used to fall back to udpin:127.0.0.1:14540 silently
    assert r.returncode == 2 and "empty connection string" in r.stderr
    r = _tiltlink("run", "--connect", "udpin:no-such-host.invalid:14540", "--no-record", "--heartbeat-timeout", "0.2")
    assert r.returncode == 2 and "unknown host 'no-such-host.invalid'" in r.stderr, r.stderr


def test_bad_numbers_and_scenario_options_are_one_line_usage_errors() -> None:
    for args, why in [
        (("--rate", "-5"), "--rate: must be a positive number"),
        (("--max-age", "nan"), "--max-age: must be a positive number"),
        (("--max-position-age", "0"), "--max-position-age: must be a positive number"),
        (("--grace", "x"), "--grace: must be a number"),
        (("--target-system", "0"), "--target-system: must be within 1..255"),
        (("--scenario", "step", "--scenario-option", "dxx=2"), "unknown option dxx (known: duration, dx, yaw_deg)"),
    ]:
        r = _tiltlink("run", "--no-record", *args)
        assert r.returncode == 2 and why in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)


def test_help_names_every_command_and_shows_defaults() -> None:
    top = " ".join(_tiltlink("--help").stdout.split())  # argparse wraps lines
    assert "see tiltlink" not in top and "bit for bit" in top and "claims as numbers" in top
    run = " ".join(_tiltlink("run", "--help").stdout.split())
    assert "(default: 0.2)" in run and "(default: hummingbird)" in run
