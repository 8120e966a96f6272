"""Real time (timer-driven, like against a real PX4): the bridge flies the SITL autopilot role paced by the
wall clock, and the built-in simulator without lockstep. Short hovers; the behaviour asserted is that hover
holds and the timer keeps (almost) every cycle on schedule. The subject is the timing, so the autopilot role
reports the true state (``--estimator ideal``): PX4's erring estimate alone puts 3-6 deg into a 1 s hover's
reduced-attitude error on this vehicle, which is not the timer's doing."""

from __future__ import annotations

from typing import Any

import pytest

from tests.harness.paths import ROOT
from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link

pytestmark = pytest.mark.e2e  # SITL subprocesses, real-time flights

CONFIG = ROOT / "configs" / "hummingbird.toml"


@pytest.mark.parametrize("output", ["rates", "motors"])
def test_realtime_hover_holds(output: str) -> None:
    rate = 250.0
    if output == "motors":
        argv = ["sim", "--config", str(CONFIG), "--port", "0", "--rate", "250", "--realtime", "--max-wall", "30"]
    else:
        port = free_udp_port()
        argv = ["autopilot", "--config", str(CONFIG), "--profile", "px4-1.14", "--port", "0"]
        argv += ["--peer", f"127.0.0.1:{port}", "--rate", "250", "--estimator", "ideal"]
    sitl = SitlProcess(argv)
    try:
        bound = sitl.wait_ready()
        url = f"tcp:127.0.0.1:{bound}" if output == "motors" else f"udpin:127.0.0.1:{port}"
        cfg = load_config(CONFIG)
        opts = BridgeOptions(output=output, connect=url, rate=rate, lockstep=False, heartbeat_timeout=10.0)
        mission = Mission(make_scenario("hover", duration=1.0), takeoff=1.0, settle=0.3, land=1.0)
        ctrl = Controller(cfg, ControllerOptions(position_integral=True))  # the flight default of `tiltlink run`
        bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), ctrl, mission, say=lambda s: None)
        stats: Any = bridge.run()
    finally:
        sitl.stop()
    s = stats.summary()
    assert stats.final_pos_err < 0.05 and stats.max_red_deg < 3.0, s
    assert stats.control_cycles > 0.8 * rate * 3.0, s  # about one cycle per period over the 3.6 s mission
    assert stats.held == 0, s
    assert 0.8 < s["realtime_factor"] < 1.2, s  # paced by the wall clock, not lockstep
