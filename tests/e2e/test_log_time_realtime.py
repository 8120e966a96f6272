"""Log time of a real-time flight: Unix wall-clock time (Foxglove shows the date; PX4's ULog lines up) while the
messages' ``t`` is the flight clock, so the log still replays cycle by cycle."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.harness.paths import ROOT
from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.bridge.recording import LOG_TIME
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.review.replay import check_telemetry, replay

CONFIG = ROOT / "configs" / "hummingbird.toml"


@pytest.mark.e2e
def test_realtime_flight_is_logged_on_unix_time_and_still_replays(tmp_path: Path) -> None:
    port = free_udp_port()
    argv = ["autopilot", "--config", str(CONFIG), "--profile", "px4-1.14", "--port", "0"]
    argv += ["--peer", f"127.0.0.1:{port}", "--rate", "250"]
    sitl = SitlProcess(argv)
    path = tmp_path / "rt.mcap"
    t0 = time.time_ns()
    try:
        sitl.wait_ready()
        cfg = load_config(CONFIG)
        opts = BridgeOptions(output="rates", connect=f"udpin:127.0.0.1:{port}", rate=250.0, lockstep=False)
        mission = Mission(make_scenario("hover", duration=0.5), takeoff=0.5, settle=0.2, land=0.5)
        meta = {"config_toml": cfg.text, "output": "rates", "log_time": LOG_TIME[False]}
        with Recorder(path, meta) as rec:
            Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, rec, lambda s: None).run()
    finally:
        sitl.stop()
    t1 = time.time_ns()
    log = read_log(path)
    assert log.tiltlink_metadata["log_time"] == "unix"
    times = [t for topic in log.channels for t in log.times(topic)]
    assert times and all(t0 <= t <= t1 for t in times)  # every message on the wall clock
    states = log.messages("/tiltlink/state")
    flight = [m["t"] for m in states]
    assert flight[-1] - flight[0] < 10.0 and flight[0] < 1e6  # t: the autopilot's clock, not Unix time
    offsets = [t * 1e-9 - m["t"] for t, m in zip(log.times("/tiltlink/state"), states, strict=True)]
    assert max(offsets) - min(offsets) < 0.05  # the two clocks run together (real time)
    assert replay(log).ok
    checked, mismatch = check_telemetry(log)
    assert mismatch is None and checked > 0
