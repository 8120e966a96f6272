"""End to end against a Zenoh client that batches as PX4's does (``python -m sitl autopilot --link zenoh
--batch-size 256``: each set point sample is a batch of its own): bursts of set points all arrive, and a path that
stops delivering them (``--stall-after``) ends the flight as a lost peer with one line saying so.

What stalled a router for good was PX4's zenoh-pico client; the zenoh-python client here, at 256-byte batches,
never stalled under the same bursts, with Zenoh's default queue or tiltlink's (its puts were dropped at the
defaults, not stalled), so the stall itself is not reproduced: these tests hold the stream's completeness and
the stall detector. Every process on free ports, stopped by its PID.
"""

from __future__ import annotations

import re
import socket
import time
from collections.abc import Iterator

import pytest
import zenoh

from tests.harness.paths import ROOT
from tiltlink.bridge import EXIT_PEER_LOST, Bridge, BridgeError, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess
from tiltlink.link.factory import make_link
from tiltlink.link.zenoh.vehicle import ZenohLink
from tiltlink.wire.cdr import CDR_LE_HEADER
from tiltlink.wire.zenoh_names import ZENOH_TOPICS

pytestmark = pytest.mark.e2e

SIH = ROOT / "configs" / "sih_quadx.toml"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def port() -> int:
    return _free_port()


@pytest.fixture
def sitl(port: int) -> Iterator[list[SitlProcess]]:
    made: list[SitlProcess] = []
    yield made
    for p in made:
        p.stop()


def _start(made: list[SitlProcess], port: int, *extra: str) -> SitlProcess:
    p = SitlProcess(["autopilot", "--link", "zenoh", "--config", str(SIH), "--connect", f"tcp/127.0.0.1:{port}",
                     "--retry", "0.2", "--batch-size", "256", *extra])  # fmt: skip
    made.append(p)
    return p


def _received(p: SitlProcess) -> int:
    for line in p.lines:
        m = re.search(r"set point messages received: (\d+)", line)
        if m:
            return int(m.group(1))
    raise AssertionError("\n".join(p.lines))


def _open(port: int, lockstep: bool) -> ZenohLink:
    link = ZenohLink("motors", load_config(SIH).geometry, f"zenoh:tcp/127.0.0.1:{port}", control_rate=1000.0,
                     lockstep=lockstep)  # fmt: skip
    link.open(20.0)
    assert link.router
    return link


def test_bursts_put_with_drop_all_reach_a_small_batch_client(sitl: list[SitlProcess], port: int) -> None:
    """The embedded router's transmit queue (TRANSPORT): bursts of 8 actuator_motors samples back to back every
    1 ms for 2 s, put with CongestionControl.DROP, all arrive (Zenoh's default queue, 2 batches, dropped 2-8 %)."""
    p = _start(sitl, port)
    link = _open(port, lockstep=True)
    try:
        assert link.session is not None
        key = link.endpoints["/fmu/in/actuator_motors"].key
        pub = link.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP)
        layout = ZENOH_TOPICS["/fmu/in/actuator_motors"].layout
        payload = layout.encode(layout.decode(CDR_LE_HEADER + bytes(layout.size)))
        attachment = bytes(33)
        sent = 0
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            for _ in range(8):
                pub.put(payload, attachment=attachment)
            sent += 8
            time.sleep(0.001)
        time.sleep(0.5)
        p.stop()
    finally:
        link.close()
    assert _received(p) == sent, (sent, p.lines[-3:])


def test_the_links_own_bursts_are_paced_and_each_paced_one_arrives(sitl: list[SitlProcess], port: int) -> None:
    """The bridge calling send_setpoint 4 times back to back every 1 ms (catch-up bursts): the link puts at most
    one per 0.75 ms, the newest, and every one it puts arrives."""
    p = _start(sitl, port)
    link = _open(port, lockstep=False)
    try:
        calls = 0
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            for _ in range(4):
                link.send_setpoint((0.0, 0.0, 0.0, 0.0), 0, True)
                calls += 1
            link.poll(0.001)
        done = time.monotonic() + 1.0
        while link.pacer.due_at() is not None and time.monotonic() < done:
            link.poll(0.01)  # the last held one goes out when due (a sample arriving first ends a poll sooner)
        time.sleep(0.5)
        p.stop()
    finally:
        link.close()
    put = calls - link.pacer.coalesced
    assert 0 < put < calls / 3 and link.pacer.due_at() is None
    assert _received(p) == put, (calls, put, p.lines[-3:])


def test_a_stalled_path_ends_the_flight_as_a_lost_peer(sitl: list[SitlProcess], port: int) -> None:
    """The SITL takes nothing from /fmu/in 1 s after arming (as PX4 behind a router that stopped forwarding),
    its offboard-loss failsafe fires 0.5 s later while the bridge still sends: exit 4 with the one line."""
    _start(sitl, port, "--stall-after", "1.0", "--of-loss-t", "0.5")
    cfg = load_config(SIH)
    opts = BridgeOptions(output="rates", connect=f"zenoh:tcp/127.0.0.1:{port}", rate=250.0, lockstep=False,
                         heartbeat_timeout=20.0)  # fmt: skip
    mission = Mission(make_scenario("hover", duration=6.0), takeoff=1.0, settle=0.5, land=1.0)
    said: list[str] = []
    bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=said.append)
    t0 = time.monotonic()
    with pytest.raises(BridgeError) as info:
        bridge.run()
    msg = str(info.value)
    assert info.value.code == EXIT_PEER_LOST and "stalled" in msg and "offboard-loss failsafe" in msg, (msg, said)
    assert "\n" not in msg and time.monotonic() - t0 < 30.0
    assert any("stall-after" in line for line in sitl[0].lines)
