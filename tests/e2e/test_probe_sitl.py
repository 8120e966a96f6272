"""``tiltlink probe``: the verdict from what PX4 said (pure), and the probe against the SITL's PX4 roles (MAVLink
px4-1.13 / px4-1.14, Zenoh, XRCE-DDS), a vehicle whose rotors contradict the config, and nothing at the address."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tiltlink.app.cli import main
from tiltlink.data import CONFIGS_DIR
from tiltlink.experiments.sitl_process import SitlProcess, free_tcp_port, free_udp_port
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.wire.mavlink import mavlink

REORDERED_X = "\n".join(
    ['layout = "custom"', "positions = [[0.2, 0.2], [-0.2, 0.2], [0.2, -0.2], [-0.2, -0.2]]",
     'spin = ["cw", "ccw", "ccw", "cw"]']
)  # fmt: skip
"""PX4's quad-x with its first and third rotors swapped: front-left cw, rear-left ccw, front-right ccw, rear-right."""
READ_ONLY_COMMANDS = {mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES}
"""The only commands the probe may send: both ask for AUTOPILOT_VERSION (no arming, no mode, no parameter set)."""


@pytest.fixture
def autopilot(request: pytest.FixtureRequest) -> Iterator[str]:
    """The SITL's PX4 on MAVLink (``request.param``: its profile, sih_quadx); yields the URL to probe."""
    port = free_udp_port()
    sitl = SitlProcess(["autopilot", "--config", "configs/sih_quadx.toml", "--profile", request.param,
                        "--port", "0", "--peer", f"127.0.0.1:{port}", "--max-wall", "60"])  # fmt: skip
    try:
        sitl.wait_ready()
        yield f"udpin:127.0.0.1:{port}"
    finally:
        sitl.stop()


@pytest.mark.e2e
@pytest.mark.parametrize(
    ("autopilot", "version", "output"), [("px4-1.13", "1.13.0", "torque-thrust"), ("px4-1.14", "1.14.0", "rates")],
    indirect=["autopilot"],
)  # fmt: skip
def test_probe_over_mavlink_reads_version_check_loss_and_outputs(
    autopilot: str, version: str, output: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    sent: list[Any] = []
    send = Connection.send
    monkeypatch.setattr(Connection, "send", lambda self, msg: (sent.append(msg), send(self, msg))[1])
    assert main(["probe", "--connect", autopilot, "--config", "sih_quadx", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["protocol"] == "MAVLink" and doc["autopilot"] == "PX4" and doc["version"] == version
    assert "SET_ATTITUDE_TARGET" in doc["capabilities"]
    assert doc["vehicle_check"].startswith("4 rotors match the config")
    assert doc["rate_loop"].startswith("PX4's rate loop"), doc["rate_loop"]
    kinds = {m.get_type() for m in sent}
    assert kinds <= {"COMMAND_LONG", "PARAM_REQUEST_READ"} and "PARAM_REQUEST_READ" in kinds, kinds  # read-only
    assert {m.command for m in sent if m.get_type() == "COMMAND_LONG"} <= READ_ONLY_COMMANDS
    assert doc["offboard_loss"]["COM_OF_LOSS_T"] == "1 s" and doc["offboard_loss"]["COM_OBL_RC_ACT"] == "position (0)"
    assert doc["ready"] and doc["verdict"].startswith(f"ready: tiltlink run --connect {autopilot} --config sih_quadx")
    assert f"--output {output}" in doc["verdict"]


@pytest.mark.e2e
@pytest.mark.parametrize("autopilot", ["px4-1.14"], indirect=True)
@pytest.mark.parametrize("config", ["hummingbird", "reordered"])
def test_probe_refuses_a_config_whose_rotors_px4_contradicts(
    autopilot: str, config: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """hummingbird: a plus layout against PX4's quad-x. reordered: sih_quadx's own rotors (the same positions and
    spins) listed in another output order, front-left first: only the order is wrong."""
    if config == "reordered":
        text = (CONFIGS_DIR / "sih_quadx.toml").read_text().replace('layout = "x"', REORDERED_X, 1)
        (tmp_path / "reordered.toml").write_text(text)
        config = str(tmp_path / "reordered.toml")
    assert main(["probe", "--connect", autopilot, "--config", config]) == 3
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("not ready: config against the vehicle: rotor 0 disagrees"), last


@pytest.mark.e2e
def test_probe_over_zenoh_reads_the_tokens(capsys: pytest.CaptureFixture[str]) -> None:
    port = free_tcp_port()
    sitl = SitlProcess(["autopilot", "--link", "zenoh", "--config", "configs/sih_quadx.toml", "--connect",
                        f"tcp/127.0.0.1:{port}", "--retry", "0.2", "--max-wall", "60"])  # fmt: skip
    try:
        code = main(["probe", "--connect", f"zenoh:tcp/127.0.0.1:{port}", "--config", "sih_quadx", "--json"])
    finally:
        sitl.stop()
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["protocol"] == "Zenoh", doc
    assert doc["outputs"] == ["motors", "torque-thrust", "rates"] and doc["verdict"].endswith("--output motors")
    assert "/fmu/in/actuator_motors" in doc["zenoh"]["subscribes"]


@pytest.mark.e2e
@pytest.mark.parametrize(
    ("px4", "version"),
    [("v1.15", "PX4 v1.15 (no _vN names, a vehicle_command replier)"), ("main", "PX4 main (_vN topic names)")],
)
def test_probe_over_xrce_answers_the_client_and_reads_its_topics(
    px4: str, version: str, capsys: pytest.CaptureFixture[str]
) -> None:
    port = free_udp_port()
    # not about time sync: 25 samples instead of PX4's 500 (6 s)
    sitl = SitlProcess(["autopilot", "--link", "xrce", "--config", "configs/sih_quadx.toml", "--agent",
                        f"127.0.0.1:{port}", "--px4-version", px4, "--max-wall", "60",
                        "--xrce-sync-samples", "25"])  # fmt: skip
    url = f"xrce:udp:127.0.0.1:{port}"
    try:
        code = main(["probe", "--connect", url, "--config", "sih_quadx", "--json"])
    finally:
        sitl.stop()
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["protocol"] == "XRCE-DDS" and doc["version"] == version, doc
    x = doc["xrce"]
    assert x["client_key"] == "00000001" and x["participant"] == "/px4_micro_xrce_dds" and x["namespace"] == ""
    assert {"/fmu/in/actuator_motors", "/fmu/in/offboard_control_mode", "/fmu/in/vehicle_command"} <= set(
        x["subscribes"]
    )
    assert "/fmu/out/vehicle_odometry" in x["publishes"]
    assert doc["outputs"] == ["motors", "torque-thrust", "rates"]
    assert doc["verdict"] == f"ready: tiltlink run --connect {url} --config sih_quadx --output motors"
    assert any(n.startswith("vehicle check:") and "over MAVLink" in n for n in doc["notes"])  # no parameters


@pytest.mark.e2e
@pytest.mark.parametrize(
    ("url", "router"),
    [("udpin:127.0.0.1:{udp}", []), ("zenoh:tcp/127.0.0.1:{tcp}", ["--no-router"]),
     ("zenoh:tcp/127.0.0.1:{tcp}", []), ("xrce:udp:127.0.0.1:{udp}", [])],
    ids=["mavlink-silent", "no-zenoh-router", "router-without-px4", "no-xrce-client"],
)  # fmt: skip
def test_nothing_at_the_url_exits_2_naming_it(url: str, router: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """router-without-px4: tiltlink's own router answers at the locator, but no PX4 declares a token there."""
    url = url.format(udp=free_udp_port(), tcp=free_tcp_port())
    assert main(["probe", "--connect", url, "--timeout", "0.5", *router]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith(f"tiltlink: error: probe: {url}: ") and err.count("\n") == 1
    if router == [] and url.startswith("zenoh:"):
        assert "no liveliness token" in err, err


def test_probe_with_an_unknown_config_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["probe", "--config", "quad9"]) == 2
    assert "bundled: hummingbird, sih_quadx" in capsys.readouterr().err


@pytest.mark.e2e
def test_probe_of_a_px4_simulator_recommends_motors(capsys: pytest.CaptureFixture[str]) -> None:
    sitl = SitlProcess(["sim", "--config", "configs/hummingbird.toml", "--port", "0", "--max-wall", "60"])
    try:
        port = sitl.wait_ready()
        code = main(["probe", "--connect", f"tcp:127.0.0.1:{port}", "--json"])
    finally:
        sitl.stop()
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["outputs"] == ["motors"], doc
    assert doc["verdict"] == f"ready: tiltlink run --connect tcp:127.0.0.1:{port} --config hummingbird --output motors"
