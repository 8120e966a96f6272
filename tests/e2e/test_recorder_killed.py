"""A recording process stopped the hard way: kill -9 mid-flight, SIGTERM and Ctrl-C, an idle writer never closed,
and a real bridge killed mid-flight all leave a file that reads back (and reviews and replays)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from tests.harness.paths import ROOT
from tiltlink.log.read import read_log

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


#: [s] of wall clock without a byte more in the log after which a bridge under test counts as hung (the machine
#: may be loaded: lockstep then runs slower than real time, but it runs)
STALL_S = 15.0

#: control cycles on disk before the real bridge is killed: 2.5 s of flight at 250 Hz
KILL_AFTER = 625


def _wait_while_writing(proc: subprocess.Popen[str], path: Path) -> int | None:
    """``proc``'s exit code once it exits, waiting as long as it keeps writing ``path``; None when it wrote
    nothing for STALL_S."""
    size, last = -1, time.monotonic()
    while proc.poll() is None:
        now_size = path.stat().st_size if path.exists() else 0
        if now_size != size:
            size, last = now_size, time.monotonic()
        elif time.monotonic() - last > STALL_S:
            return None
        time.sleep(0.1)
    return proc.returncode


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
    its last chunk; SIGTERM: the Recorder turns it into SystemExit and the file is finished). At 250 Hz, killed
    once 2.5 s of flight are on disk: the recorder's kill paths do not depend on the rate, and a 1 kHz flight
    costs 2.6 times the wall time per simulated second (lockstep)."""
    import re
    import threading

    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    config = str(ROOT / "configs" / "hummingbird.toml")
    sim = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl",
            "sim",
            "--config",
            config,
            "--port",
            "0",
            "--rate",
            "250",
            "--max-wall",
            "600",
        ],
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
                "--rate",
                "250",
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
        n = 0
        last_n, last_progress = -1, time.monotonic()
        while bridge.poll() is None and time.monotonic() - last_progress < STALL_S:
            time.sleep(0.2)
            if path.exists() and path.stat().st_size > 8:
                n = read_log(path).counts().get("/tiltlink/control", 0)
                if n >= KILL_AFTER:
                    break
                if n > last_n:
                    last_n, last_progress = n, time.monotonic()
        if n < KILL_AFTER:
            errors.flush()
            tail = (tmp_path / "bridge.err").read_text()[-800:]
            pytest.fail(f"bridge recorded only {n} control cycles (rc={bridge.poll()}):\n{tail}")
        os.kill(bridge.pid, sig)
        # SIGKILL cannot be caught; SIGTERM lands (seconds of lockstep flight: on a loaded machine tens of wall
        # seconds), disarms and exits 130 like Ctrl-C (see test_bridge_cli)
        rc = _wait_while_writing(bridge, path)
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
