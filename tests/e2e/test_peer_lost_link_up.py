"""End to end: the peer goes silent while its link stays up, over both links. The SITL's process is stopped
(SIGSTOP, by its PID) 0.5 s into the hover: over MAVLink its UDP socket stays bound, over a serial line (a pty
pair) its end stays open, so there is no hang-up, only no bytes; over Zenoh its session to the
router the bridge embeds stays open (the kernel keeps the TCP connection); nothing more comes from it, and set
points still go out without an error. The flight ends as for a lost peer: exit 4 with the one-line reason, within
about peer_timeout. (grace > peer_timeout, so the peer's silence is what is reported, not the stale telemetry that
the safety gate stops on first by default.) The SITL is continued and stopped by its PID whatever happens.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

from tests.harness.paths import ROOT
from tests.harness.procs import free_port
from tiltlink.bridge import EXIT_PEER_LOST, Bridge, BridgeError, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link

pytestmark = pytest.mark.e2e

PEER_TIMEOUT = 0.5  # [s]


def _sitl(link: str, tmp: Path) -> tuple[SitlProcess, str, str]:
    """The SITL's PX4 role for ``link``, the bridge's connection string, and the vehicle file."""
    if link == "serial":
        config = str(ROOT / "configs" / "sih_quadx.toml")
        tty = tmp / "ttyPX4"
        sitl = SitlProcess(["autopilot", "--config", config, "--serial", f"pty:{tty}", "--rate", "250"])
        deadline = time.monotonic() + 15.0
        while not tty.is_symlink() and time.monotonic() < deadline and sitl.proc.poll() is None:
            time.sleep(0.05)
        return sitl, f"serial:{tty}", config
    if link == "mavlink":
        config = str(ROOT / "configs" / "hummingbird.toml")
        port = free_udp_port()
        argv = ["autopilot", "--config", config, "--port", "0", "--peer", f"127.0.0.1:{port}", "--rate", "250"]
        return SitlProcess(argv), f"udpin:127.0.0.1:{port}", config
    config = str(ROOT / "configs" / "sih_quadx.toml")
    locator = f"tcp/127.0.0.1:{free_port()}"
    argv = ["autopilot", "--link", "zenoh", "--config", config, "--connect", locator, "--retry", "0.2"]
    return SitlProcess(argv), f"zenoh:{locator}", config


@pytest.mark.parametrize(("link", "reason"), [("mavlink", "no heartbeat from system 1"),
                                              ("serial", "no heartbeat from system 1"),
                                              ("zenoh", "PX4 went silent (tiltlink is the router)")])  # fmt: skip
def test_a_peer_silent_with_its_link_up_ends_the_flight_as_lost(link: str, reason: str, tmp_path: Path) -> None:
    sitl, url, config = _sitl(link, tmp_path)
    stopped: list[float] = []
    try:
        cfg = load_config(config)
        opts = BridgeOptions(output="rates", connect=url, rate=250.0, lockstep=False, heartbeat_timeout=20.0,
                             peer_timeout=PEER_TIMEOUT, grace=2.0)  # fmt: skip
        mission = Mission(make_scenario("hover", duration=3.0), takeoff=1.0, settle=0.5, land=1.0)
        said: list[str] = []
        bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=said.append)

        def freeze_the_sitl() -> None:
            while bridge.stage != "flying":
                time.sleep(0.01)
            time.sleep(2.0)  # 0.5 s into the hover
            os.kill(sitl.proc.pid, signal.SIGSTOP)
            stopped.append(time.monotonic())

        threading.Thread(target=freeze_the_sitl, daemon=True).start()
        with pytest.raises(BridgeError) as info:
            bridge.run()
        ended = time.monotonic()
    finally:
        if sitl.proc.poll() is None:
            os.kill(sitl.proc.pid, signal.SIGCONT)
        sitl.stop()
    msg = str(info.value)
    assert stopped, (msg, said)  # the SITL was frozen while flying, not lost before
    assert info.value.code == EXIT_PEER_LOST and msg.startswith("peer lost: ") and reason in msg, (msg, said)
    assert "\n" not in msg and ended - stopped[0] < PEER_TIMEOUT + 2.0, (ended - stopped[0], msg)
