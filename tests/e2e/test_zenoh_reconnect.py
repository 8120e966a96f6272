"""End to end: ``--reconnect`` over Zenoh. The router (a process of its own; the bridge and the SITL's PX4 role
are its clients) goes away 0.5 s into the hover for 0.3, 1.5 or 3 s and comes back on the same port: both sessions
reconnect by themselves, and the flight resumes from where the vehicle is and finishes the mission, as over
MAVLink (tests/e2e/test_fault_proxy_flight.py). The SITL's failsafe is ``hold`` (after COM_OF_LOSS_T, 1 s), so the
vehicle is still in the air after 3 s. A reconnect test, not a flight-quality one: the SITL reports its true state
(``--estimator ideal``; PX4's estimator errors leave a steady ~0.2 m position error in a hover this short).
Every process on free ports, stopped by its PID.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from tests.harness.paths import ROOT
from tests.harness.procs import free_port
from tests.harness.zenoh_router import ZenohRouter
from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess
from tiltlink.link.factory import make_link

pytestmark = pytest.mark.e2e

SIH = ROOT / "configs" / "sih_quadx.toml"


@pytest.fixture
def router() -> Iterator[ZenohRouter]:
    r = ZenohRouter(f"tcp/127.0.0.1:{free_port()}")
    yield r
    r.stop()


@pytest.mark.parametrize("gap", [0.3, 1.5, 3.0])
def test_reconnect_resumes_after_the_router_was_gone(router: ZenohRouter, gap: float) -> None:
    sitl = SitlProcess(["autopilot", "--link", "zenoh", "--config", str(SIH), "--connect", router.locator,
                        "--retry", "0.2", "--rate", "250", "--failsafe", "hold", "--estimator", "ideal"])  # fmt: skip
    try:
        cfg = load_config(SIH)
        opts = BridgeOptions(output="rates", connect=f"zenoh:{router.locator}", rate=250.0, lockstep=False,
                             heartbeat_timeout=20.0, reconnect=True, embed_router=False)  # fmt: skip
        mission = Mission(make_scenario("hover", duration=2.5), takeoff=1.0, settle=0.5, land=1.0)
        said: list[str] = []
        bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=said.append)
        outage = threading.Event()

        def take_the_router_away() -> None:
            while bridge.stage != "flying":
                time.sleep(0.01)
            time.sleep(2.0)  # 0.5 s into the hover
            router.restart_after(gap)
            outage.set()

        threading.Thread(target=take_the_router_away, daemon=True).start()
        stats = bridge.run()
    finally:
        sitl.stop()
    log = "\n".join(said)
    assert outage.is_set() and not bridge.link.router, log  # the router did go away; the bridge was its client
    assert stats.reconnects == 1 and any("resumed: mission time" in s for s in said), log
    assert stats.final_pos_err < 0.1, (stats.summary(), log)
