"""End to end on a serial line: the SITL's autopilot makes a pseudo-terminal pair (``--serial pty:LINK``) and
paces its output at the baud rate as a UART would; the bridge opens LINK as it would /dev/serial/by-id/...
A MAVLink flight (rates, lockstep), an XRCE-DDS flight of the motors output (lockstep), the line pulled mid-flight
and plugged back under the same name with ``--reconnect``, a second bridge on the same port refused, and
``tiltlink probe`` over both protocols on the line.

Every SITL is stopped by its PID, even on failure (``SitlProcess``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tiltlink.app.cli import main
from tiltlink.bridge import Bridge, BridgeError, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess
from tiltlink.link.factory import make_link
from tiltlink.link.serial_port import SerialPort, parse_serial

pytestmark = pytest.mark.e2e

SIH = ROOT / "configs" / "sih_quadx.toml"
RATE = 250.0


@pytest.fixture
def sitl(tmp_path: Path) -> Iterator[Callable[..., tuple[SitlProcess, Path]]]:
    made: list[SitlProcess] = []

    def start(*extra: str, lockstep: bool = True) -> tuple[SitlProcess, Path]:
        link = tmp_path / f"ttyPX4-{len(made)}"
        argv = ["autopilot", "--config", str(SIH), "--serial", f"pty:{link}:921600", "--rate", f"{RATE:g}", *extra]
        if lockstep:
            argv.append("--lockstep")
        p = SitlProcess(argv)
        made.append(p)
        deadline = time.monotonic() + 15.0
        while not link.is_symlink():
            if time.monotonic() > deadline or p.proc.poll() is not None:
                raise RuntimeError("the SITL made no pty:\n" + "\n".join(p.lines))
            time.sleep(0.05)
        return p, link

    yield start
    for p in made:
        p.stop()


def _bridge(connect: str, output: str, hover: float = 1.0, lockstep: bool = True, say: Any = None, **kw: Any) -> Bridge:
    cfg = load_config(SIH)
    opts = BridgeOptions(output=output, connect=connect, rate=RATE, lockstep=lockstep, heartbeat_timeout=20.0, **kw)
    mission = Mission(make_scenario("hover", duration=hover), takeoff=1.0, settle=0.5, land=1.0)
    return Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=say)


def test_mavlink_flight_over_a_serial_line(sitl: Any) -> None:
    _, link = sitl()
    said: list[str] = []
    bridge = _bridge(f"serial:{link}", "rates", say=lambda text, *a: said.append(text))
    stats = bridge.run()
    assert stats.control_cycles > 0.8 * RATE * 3.0 and stats.final_pos_err < 0.1, stats.summary()
    assert any("921600 baud:" in s and "used at 250 Hz" in s for s in said), said
    rates = bridge.link.rates()
    assert rates.get("ATTITUDE_QUATERNION", 0.0) > 0 and rates.get("LOCAL_POSITION_NED", 0.0) > 0


def test_xrce_motors_flight_over_a_serial_line(sitl: Any) -> None:
    _, link = sitl("--link", "xrce")
    said: list[str] = []
    bridge = _bridge(f"xrce:serial:{link}", "motors", say=lambda text, *a: said.append(text))
    stats = bridge.run()
    assert stats.control_cycles > 0.8 * RATE * 3.0 and stats.final_pos_err < 0.1, stats.summary()
    agent: Any = bridge.link.agent  # type: ignore[attr-defined]
    assert agent.resolved.px4_version == "main" and agent.bad == 0
    assert any("PX4's fixed uXRCE-DDS publications" in s for s in said), said


def test_the_line_pulled_mid_flight_and_plugged_back(sitl: Any) -> None:
    _, link = sitl("--serial-unplug", "7:1.0", "--of-loss-t", "5", lockstep=False)
    said: list[str] = []
    # max_age 0.2 s: at load 8 the 50 ms default stopped the stream before the line was pulled ("attitude
    # telemetry stale by its sample time (53 ms old ...)"), and PX4's failsafe landed it: not what this tests
    bridge = _bridge(f"serial:{link}", "rates", hover=10.0, lockstep=False, reconnect=True, max_age=0.2,
                     say=lambda text, *a: said.append(text))  # fmt: skip
    stats = bridge.run()
    log = "\n".join(said)
    assert stats.reconnects >= 1 and "the serial port went away" in log and "telemetry back" in log, log
    assert "resumed" in log and stats.final_pos_err < 0.2, log


def test_a_second_bridge_on_the_port_is_refused(sitl: Any) -> None:
    _, link = sitl()
    first = SerialPort(parse_serial(str(link)))
    first.open()
    try:
        with pytest.raises(BridgeError, match="in use by another program"):
            _bridge(f"serial:{link}", "rates").run()
    finally:
        first.close()


@pytest.mark.parametrize(
    ("link", "protocol", "output"), [("mavlink", "MAVLink", "rates"), ("xrce", "XRCE-DDS", "motors")]
)  # fmt: skip
def test_probe_over_a_serial_line(
    sitl: Any, link: str, protocol: str, output: str, capsys: pytest.CaptureFixture[str]
) -> None:
    # not about time sync: 25 samples instead of PX4's 500 (6 s)
    _, tty = sitl("--link", link, "--xrce-sync-samples", "25", lockstep=False)
    url = f"serial:{tty}" if link == "mavlink" else f"xrce:serial:{tty}"
    assert main(["probe", "--connect", url, "--config", "sih_quadx", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["protocol"] == protocol and doc["ready"], doc
    assert doc["verdict"].startswith(f"ready: tiltlink run --connect {url} --config sih_quadx --output {output}")
    if link == "mavlink":
        assert doc["version"] == "1.14.0" and doc["vehicle_check"].startswith("4 rotors match the config")
    else:
        assert "/fmu/out/vehicle_odometry" in doc["xrce"]["publishes"]
