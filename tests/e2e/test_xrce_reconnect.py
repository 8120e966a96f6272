"""End to end over uXRCE-DDS: ``--reconnect`` when PX4 re-creates its session, and a sequence-number wrap.

- The agent unreachable for longer than PX4's patience (a fault proxy blacks out both ways for 7.5 s): PX4's
  client gets no answer to four in-session pings (about 6 s), deletes its session and pings again; when the agent
  answers it creates a new session (time sync, every entity again). The bridge, with ``--reconnect``, takes the new
  session, waits for fresh telemetry in PX4's hold failsafe, switches to OFFBOARD again and finishes the mission.
- The SITL's best-effort output stream starting at 65500 (``--xrce-seq-start``): its sequence numbers wrap to 0
  within the first second of telemetry, and not one sample is dropped as stale.

Protocol tests: the SITL reports its true state (``--estimator ideal``; with PX4's estimator errors the resumed
hover ends about 0.2 m off). Every process is started here on free UDP ports and stopped by its PID. Each
session's time sync ends after 25 good samples (tests.harness.sitl_roles; PX4 takes 500, about 6 s, which would add
to the blackout).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tests.harness.sitl_roles import RATE, xrce_autopilot
from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.fault_proxy import FaultProxy
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link

pytestmark = pytest.mark.e2e


SIH = ROOT / "configs" / "sih_quadx.toml"
BLACKOUT = 7.5  # [s] longer than PX4's four unanswered in-session pings (about 6 s)
#: [s] of hover: the vehicle climbs on PX4's held set point until its failsafe (2 s or more), and the way back to
#: the mission's path after the resume took 3.2-4 s here, so a 3 s hover could end before it (no hover error left)
HOVER = 6.0


@pytest.fixture
def px4(sitl_procs: Callable[..., SitlProcess]) -> Callable[..., SitlProcess]:
    """``px4(agent_port, *extra)``: the SITL's PX4 uXRCE-DDS client reporting its true state, in real time unless
    ``extra`` says ``--lockstep``; stopped by PID at teardown."""
    return lambda port, *extra: sitl_procs(xrce_autopilot(port, "--estimator", "ideal", *extra, lockstep=False))


def _bridge(port: int, output: str, hover: float, said: list[str], lockstep: bool = False, **kw: Any) -> Bridge:
    cfg = load_config(SIH)
    opts = BridgeOptions(output=output, connect=f"xrce:udp:127.0.0.1:{port}", rate=RATE, lockstep=lockstep,
                         heartbeat_timeout=20.0, **kw)  # fmt: skip
    mission = Mission(make_scenario("hover", duration=hover), takeoff=1.0, settle=0.5, land=1.0)
    return Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=said.append)


def test_reconnect_resumes_when_px4_re_creates_its_session(px4: Any) -> None:
    agent_port = free_udp_port()
    proxy = FaultProxy(None, agent_port).start()
    try:
        sitl = px4(proxy.vehicle_port, "--failsafe", "hold")
        said: list[str] = []
        bridge = _bridge(agent_port, "rates", hover=HOVER, said=said, reconnect=True)

        def blackout() -> None:
            while bridge.stage != "flying" and sitl.proc.poll() is None:
                time.sleep(0.02)
            time.sleep(0.5)
            proxy.blackout(BLACKOUT)

        threading.Thread(target=blackout, daemon=True).start()
        stats = bridge.run()
    finally:
        proxy.stop()
    log = "\n".join(said)
    link: Any = bridge.link
    assert stats.reconnects == 1 and any("resumed: mission time" in s for s in said), log
    assert stats.final_pos_err < 0.1, (stats.summary(), log)
    assert link.agent.sessions == 2 and any("created a new uXRCE-DDS session" in s for s in said), log
    assert proxy.report()["down"]["blacked_out"] > 100, proxy.report()  # the blackout did happen
    sitl.stop()
    assert sum("xrce: session with the agent" in line for line in sitl.lines) == 2, sitl.lines[-8:]


def test_a_sequence_number_wrap_loses_no_sample(px4: Any) -> None:
    port = free_udp_port()
    sitl = px4(port, "--xrce-seq-start", "65500", "--lockstep")
    bridge = _bridge(port, "motors", hover=1.0, said=[], lockstep=True)
    stats = bridge.run()
    link: Any = bridge.link
    assert stats.final_pos_err < 0.1, stats.summary()
    session = link.agent.session
    wrapped = session.best_effort_in[0x01].last
    assert wrapped is not None and wrapped < 65500, wrapped  # past 65535 and round to small numbers again
    assert session.stale_samples == 0 and link.agent.bad == 0 and link.agent.sessions == 1
    sitl.stop()
