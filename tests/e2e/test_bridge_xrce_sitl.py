"""End to end over uXRCE-DDS: the bridge as the agent of the SITL's PX4 client (``python -m sitl autopilot --link
xrce``): the three outputs, motors without the thrust hint (PX4's land detector disarms in the air), garbage and a
second client during a flight, PX4 going silent, the agent's port already taken, and ``tiltlink demo --link xrce``
as a user runs it.

Every process is started here on a free UDP port and stopped by its PID (``sitl_procs``); the SITL's command line
is tests.harness.sitl_roles.xrce_autopilot (its time sync ends after 25 good samples, not PX4's 500).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tests.harness.procs import PYTHON, Proc
from tests.harness.sitl_roles import RATE, xrce_autopilot
from tiltlink.bridge import EXIT_HANDSHAKE, EXIT_PEER_LOST, Bridge, BridgeError, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link

pytestmark = pytest.mark.e2e

SIH = ROOT / "configs" / "sih_quadx.toml"


@pytest.fixture
def px4(sitl_procs: Callable[..., SitlProcess]) -> Callable[..., SitlProcess]:
    """``px4(agent_port, *extra, lockstep=True)``: the SITL's PX4 uXRCE-DDS client, stopped by PID at teardown."""
    return lambda port, *extra, lockstep=True: sitl_procs(xrce_autopilot(port, *extra, lockstep=lockstep))


def _bridge(port: int, output: str, hover: float = 1.0, lockstep: bool = True, **kw: Any) -> Bridge:
    cfg = load_config(SIH)
    opts = BridgeOptions(output=output, connect=f"xrce:udp:127.0.0.1:{port}", rate=RATE, lockstep=lockstep,
                         heartbeat_timeout=20.0, **kw)  # fmt: skip
    mission = Mission(make_scenario("hover", duration=hover), takeoff=1.0, settle=0.5, land=1.0)
    ctrl = Controller(cfg, ControllerOptions(position_integral=True))  # the flight default of `tiltlink run`
    return Bridge(opts, lambda: make_link(opts, cfg.geometry), ctrl, mission, say=lambda *a: None)


@pytest.mark.parametrize(("output", "lockstep"), [("motors", True), ("torque-thrust", True), ("rates", False)])
def test_hover_over_xrce(px4: Any, output: str, lockstep: bool) -> None:
    """Flown as ``tiltlink run`` flies: PX4's erring estimate (the SITL's default) and the position integral on,
    which takes the 0.1 m the PD loop (48) alone missed by (0.114 m, rates) out of the estimate's error."""
    port = free_udp_port()
    px4(port, lockstep=lockstep)
    bridge = _bridge(port, output, lockstep=lockstep)
    stats = bridge.run()
    assert stats.control_cycles > 0.8 * RATE * 3.0 and stats.final_pos_err < 0.1, stats.summary()
    link: Any = bridge.link
    assert link.agent.resolved.px4_version == "main" and link.agent.bad == 0 and link.bad == 0


def test_motors_without_the_thrust_hint_are_disarmed_in_the_air(px4: Any) -> None:
    """As on PX4 without a distance sensor: the land detector reads zero throttle and disarms a hovering vehicle."""
    port = free_udp_port()
    sitl = px4(port)
    with pytest.raises(BridgeError) as info:
        _bridge(port, "motors", hover=6.0, thrust_hint=False).run()
    assert info.value.code == EXIT_HANDSHAKE and "disarmed during the flight" in str(info.value)
    sitl.stop()
    assert any("Disarmed by landing" in line for line in sitl.lines), sitl.lines[-5:]


def test_garbage_and_a_second_client_during_a_flight_are_counted(px4: Any) -> None:
    port = free_udp_port()
    px4(port, "--estimator", "ideal", lockstep=False)  # about the session, not the estimator: the true state
    bridge = _bridge(port, "rates", lockstep=False)
    stop = threading.Event()

    def intruder() -> None:  # once PX4's session is up (before it, the first client to connect would be served)
        while bridge.stage != "flying" and not stop.is_set():
            time.sleep(0.02)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            ping = bytes.fromhex("8000000002010800000afffd02000000")
            create_client = bytes.fromhex("8000000000011000585243450100010f000000098100fc01")
            while not stop.wait(0.05):
                for d in (b"\x00", os.urandom(37), ping, create_client, b"\x81\x01\x00\x00\x07\x01\xff\x00"):
                    s.sendto(d, ("127.0.0.1", port))

    t = threading.Thread(target=intruder, daemon=True)
    t.start()
    try:
        stats = bridge.run()
    finally:
        stop.set()
        t.join(2.0)
    link: Any = bridge.link
    assert stats.final_pos_err < 0.1, stats.summary()
    assert link.ignored > 10 and link.agent.bad > 10 and link.agent.sessions == 1


def test_px4_going_silent_is_a_lost_peer(px4: Any) -> None:
    port = free_udp_port()
    sitl = px4(port, lockstep=False)
    bridge = _bridge(port, "rates", hover=5.0, lockstep=False, peer_timeout=0.5, grace=2.0, max_age=0.2)

    def freeze() -> None:
        while bridge.stage != "flying":
            time.sleep(0.02)
        time.sleep(0.5)
        os.kill(sitl.proc.pid, signal.SIGSTOP)

    threading.Thread(target=freeze, daemon=True).start()
    try:
        with pytest.raises(BridgeError) as info:
            bridge.run()
    finally:
        os.kill(sitl.proc.pid, signal.SIGCONT)
    assert info.value.code == EXIT_PEER_LOST and "nothing from PX4's uXRCE-DDS session" in str(info.value)


def test_the_agent_port_taken_is_exit_3() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        p = Proc([PYTHON, "-m", "tiltlink.app.cli", "run", "--connect", f"xrce:udp:127.0.0.1:{port}",
                  "--config", str(SIH), "--no-record"])  # fmt: skip
        try:
            rc = p.wait(60.0)
        finally:
            p.stop()
    errors = [line for line in p.stderr_lines if "error" in line]
    assert rc == 3 and len(errors) == 1, p.stderr
    assert f"UDP port {port} is in use (a MicroXRCEAgent" in errors[0] and "--connect xrce:udp:" in errors[0]


def test_demo_over_xrce_flies_the_full_controller(tmp_path: Any) -> None:
    """``tiltlink demo --link xrce``, one command: the SITL's PX4 uXRCE-DDS client against the demo as its agent,
    actuator_motors with the thrust hint, the step flown and summarized; the log holds XRCE's channels."""
    from mcap.reader import make_reader

    log = tmp_path / "demo-xrce.mcap"
    p = Proc([PYTHON, "-m", "tiltlink.app.cli", "demo", "--link", "xrce", "--rate", "250", "--record", str(log),
              "-q", "--json"])  # fmt: skip
    try:
        rc = p.wait(180.0)
    finally:
        p.stop()
    assert rc == 0, p.stderr
    summary = json.loads(p.stdout_lines[-1])
    assert summary["exit_code"] == 0 and summary["max_yaw_err_deg"] > 120 and summary["final_pos_err_m"] < 0.05
    assert "--link xrce" in summary["sitl"] and summary["ignored_messages"] == 0
    with open(log, "rb") as f:
        topics = {ch.topic for ch in make_reader(f).get_summary().channels.values()}
    assert any(t.endswith("/fmu/in/actuator_motors") for t in topics), topics
    assert any(t.endswith("/fmu/in/vehicle_thrust_setpoint") for t in topics), topics
