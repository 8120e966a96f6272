"""End to end over Zenoh: the bridge against the SITL's PX4 Zenoh role (``python -m sitl autopilot --link zenoh``),
the three outputs, a second vehicle on the domain, and the router going away mid-flight.

The SITL is a Zenoh client (as PX4 is) of the router the bridge embeds, or of a router process the test starts;
every process is started here on free ports and stopped by its PID.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tests.harness.sitl_roles import RATE, zenoh_autopilot
from tests.harness.zenoh_router import ZenohRouter
from tiltlink.bridge import EXIT_PEER_LOST, Bridge, BridgeError, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess
from tiltlink.link.factory import make_link

pytestmark = pytest.mark.e2e

SIH = ROOT / "configs" / "sih_quadx.toml"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def procs(sitl_procs: Callable[..., SitlProcess]) -> Callable[..., SitlProcess]:
    """``procs(router_port, *extra, lockstep=True)``: the SITL's PX4 Zenoh role, stopped by PID at teardown."""
    return lambda port, *extra, lockstep=True: sitl_procs(zenoh_autopilot(port, *extra, lockstep=lockstep))


def _bridge(
    port: int, output: str, scenario: str = "hover", lockstep: bool = True, duration: float | None = None, **kw: Any
) -> Bridge:
    cfg = load_config(SIH)
    opts = BridgeOptions(output=output, connect=f"zenoh:tcp/127.0.0.1:{port}", rate=RATE, lockstep=lockstep,
                         heartbeat_timeout=20.0, **kw)  # fmt: skip
    duration = duration or {"hover": 1.0, "step": 4.0}[scenario]
    mission = Mission(make_scenario(scenario, duration=duration), takeoff=1.0, settle=0.5, land=1.0)
    ctrl = Controller(cfg, ControllerOptions(position_integral=True))  # the flight default of `tiltlink run`
    return Bridge(opts, lambda: make_link(opts, cfg.geometry), ctrl, mission, say=lambda s: None)


@pytest.mark.parametrize(
    ("output", "lockstep"),
    [("motors", True), ("torque-thrust", True), ("rates", True), ("rates", False)],
)
def test_the_step_converges_over_zenoh(procs: Any, output: str, lockstep: bool) -> None:
    """In lockstep one cycle per SITL step, each on that step's whole state, so the same flight every time; rates
    also in real time, as against PX4. ``skipped`` counts steps that got no cycle of their own: a few at start-up
    (the bridge's unstamped start set points each step the clock), about 600 per flight when the link queued
    topics out of order and the SITL stamped attitude at physics substeps (a step answered twice, the set
    points in flight piling up: the divergence CI saw). Flown as ``tiltlink run`` flies, on PX4's erring estimate
    (the SITL's default) with the position integral on: (48) alone stopped 0.15 m short (torque-thrust)."""
    port = _free_port()
    procs(port, lockstep=lockstep)
    # rates in real time: PX4's own yaw-rate loop overshoots the 135 deg step by about 30 deg (docs/px4.md), and
    # on a loaded machine its last degrees took past 4 s (5.03 deg at the end beside two busy processes): 5 s
    stats = _bridge(port, output, "step", lockstep=lockstep, duration=None if lockstep else 5.0).run()
    s = stats.summary()
    assert stats.max_yaw_deg > 120.0 and stats.max_red_deg > 10.0, s  # flew the 2 m / 135 deg step
    assert stats.final_pos_err < 0.1 and abs(stats.final_yaw_deg) < 5.0, s
    if lockstep:
        assert stats.skipped < 50, s


def test_a_second_vehicle_on_the_domain_is_ignored(procs: Any) -> None:
    port = _free_port()
    procs(port, "--estimator", "ideal")  # about which vehicle is heard, not the estimator: the true state
    procs(port, "--sysid", "2", lockstep=False)  # another PX4 on the same router and domain
    bridge = _bridge(port, "motors")
    stats = bridge.run()
    assert stats.control_cycles > 0.9 * RATE * 3.5 and stats.final_pos_err < 0.05
    assert bridge.link.ignored > 50 and bridge.link.telemetry.status.system_id == 1


def test_the_router_going_away_mid_flight_is_a_lost_peer(procs: Any) -> None:
    port = _free_port()
    router = ZenohRouter(f"tcp/127.0.0.1:{port}")  # stopped by PID below, even on failure
    try:
        procs(port, lockstep=False)
        bridge = _bridge(port, "rates", lockstep=False, peer_timeout=0.5, grace=2.0, max_age=0.2)

        def kill_router() -> None:
            while bridge.stage != "flying":
                time.sleep(0.01)
            time.sleep(0.5)
            router.kill()

        threading.Thread(target=kill_router, daemon=True).start()
        t0 = time.monotonic()
        with pytest.raises(BridgeError) as info:
            bridge.run()
        assert info.value.code == EXIT_PEER_LOST and "PX4 or the router went away" in str(info.value)
        assert not bridge.link.router and time.monotonic() - t0 < 30.0  # the bridge was a client of it
    finally:
        router.stop()
