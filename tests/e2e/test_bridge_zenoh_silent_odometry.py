"""End to end over Zenoh with PX4 main's silent vehicle_odometry (``--fault silent-odometry``: its token declared,
no sample): the bridge flies the 2 m / 135 deg step from vehicle_attitude + vehicle_local_position, says which
sources it uses and names the silent topic. The SITL is a client of the router the bridge embeds, on a free port,
stopped by its PID.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tests.harness.procs import free_port
from tests.harness.sitl_roles import RATE, zenoh_autopilot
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
def sitl(sitl_procs: Callable[..., SitlProcess]) -> Callable[..., SitlProcess]:
    """``sitl(router_port, *extra)``: the SITL's PX4 Zenoh role with a silent vehicle_odometry, in lockstep."""
    return lambda port, *extra: sitl_procs(zenoh_autopilot(port, "--fault", "silent-odometry", *extra))


@pytest.mark.parametrize(
    ("extra", "rates"),
    [((), "vehicle_attitude differenced (low-pass 40 Hz)"), (("--angular-velocity",), "vehicle_angular_velocity")],
)
def test_the_step_converges_without_vehicle_odometry(sitl: Any, extra: tuple[str, ...], rates: str) -> None:
    port = free_port()
    sitl(port, *extra)
    cfg = load_config(SIH)
    opts = BridgeOptions(output="motors", connect=f"zenoh:tcp/127.0.0.1:{port}", rate=RATE, lockstep=True,
                         heartbeat_timeout=20.0)  # fmt: skip
    said: list[str] = []
    mission = Mission(make_scenario("step", duration=4.0), takeoff=1.0, settle=0.5, land=1.0)
    bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=said.append)
    stats = bridge.run()
    s = stats.summary()
    line = f"attitude: vehicle_attitude, rates: {rates}, position: vehicle_local_position"
    assert any(line in text for text in said), said  # said at connect time
    assert any("/fmu/out/vehicle_odometry" in text and "sent no sample" in text for text in said), said
    assert stats.max_yaw_deg > 120.0 and stats.max_red_deg > 10.0, s  # flew the 2 m / 135 deg step
    assert stats.final_pos_err < 0.1 and abs(stats.final_yaw_deg) < 5.0, s
    tel = bridge.link.telemetry  # type: ignore[attr-defined]
    if not extra:
        assert tel.n_differenced > 0.9 * tel.n_att, (tel.n_differenced, tel.n_att)
    else:
        assert tel.n_differenced < 0.05 * tel.n_att, (tel.n_differenced, tel.n_att)
