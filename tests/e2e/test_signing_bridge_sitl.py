"""End to end (issue 14 item 8): the bridge with a signing key against the SITL's autopilot with the same key flies;
with another key the handshake fails with a clear error; frames injected into the SITL that are unsigned, MAVLink 1,
forged, replayed or a minute old are dropped and counted, never obeyed; a --zenoh-config file is applied."""

from __future__ import annotations

import hashlib
import re
import socket
import time
from pathlib import Path

import pytest

from tests.harness.paths import ROOT
from tiltlink.bridge import EXIT_NO_PEER, Bridge, BridgeError, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_tcp_port, free_udp_port
from tiltlink.link.factory import make_link
from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.signing import MAX_BEHIND, Signing, wall_timestamp

pytestmark = pytest.mark.e2e

HUMMINGBIRD = ROOT / "configs" / "hummingbird.toml"
PASS = "tiltlink e2e passphrase"
KEY = hashlib.sha256(PASS.encode()).digest()


def _autopilot(tmp_path: Path, peer: int, *extra: str) -> SitlProcess:
    key = tmp_path / "key.txt"
    key.write_text(PASS + "\n")
    argv = ["autopilot", "--config", str(HUMMINGBIRD), "--port", "0", "--peer", f"127.0.0.1:{peer}"]
    argv += ["--estimator", "ideal"]  # a protocol test: the true state, not PX4's estimator errors
    return SitlProcess([*argv, "--signing-key", str(key), *extra])


def _counters(p: SitlProcess) -> dict[str, int]:
    """The SITL's exit counters (``sitl autopilot: counted KIND: N, ...``) after it stopped."""
    line = next((s for s in p.lines if s.startswith("sitl autopilot: counted ")), "")
    items = (item.rpartition(": ") for item in line.removeprefix("sitl autopilot: counted ").split(", ") if item)
    return {k: int(v) for k, _, v in items}


def _bridge(url: str, key: bytes, heartbeat_timeout: float = 10.0) -> Bridge:
    cfg = load_config(HUMMINGBIRD)
    opts = BridgeOptions(
        output="rates", connect=url, rate=250.0, lockstep=True, heartbeat_timeout=heartbeat_timeout, signing_key=key
    )
    mission = Mission(make_scenario("hover", duration=0.5), takeoff=1.0, settle=0.3, land=1.0)
    return Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, say=lambda s: None)


def test_the_same_key_on_both_sides_flies(tmp_path: Path) -> None:
    peer = free_udp_port()
    p = _autopilot(tmp_path, peer, "--lockstep")
    try:
        p.wait_ready()
        bridge = _bridge(f"udpin:127.0.0.1:{peer}", KEY)
        stats = bridge.run()
        signing = bridge.link.signing  # type: ignore[attr-defined]
    finally:
        rc = p.stop()
    assert rc == 0
    assert stats.control_cycles > 500 and stats.final_pos_err < 0.05, stats.summary()
    assert signing.accepted > 1000 and signing.rejected_total() == 0
    assert not any(k.startswith("dropped by signing") for k in _counters(p)), p.lines[-4:]
    assert any(re.search(r"signing accepted [1-9]\d{2,} frames", s) for s in p.lines), p.lines[-4:]


def test_another_key_fails_the_handshake_with_a_clear_error(tmp_path: Path) -> None:
    peer = free_udp_port()
    p = _autopilot(tmp_path, peer, "--lockstep")
    try:
        p.wait_ready()
        bridge = _bridge(f"udpin:127.0.0.1:{peer}", hashlib.sha256(b"wrong").digest(), heartbeat_timeout=2.0)
        with pytest.raises(BridgeError) as exc:
            bridge.run()
    finally:
        p.stop()
    assert exc.value.code == EXIT_NO_PEER
    assert "no signed heartbeat accepted" in str(exc.value) and "bad signature" in str(exc.value)
    assert "wrong --signing-key" in str(exc.value)


def _disarm(mav: mavlink.MAVLink, confirmation: int) -> bytes:
    """COMMAND_LONG COMPONENT_ARM_DISARM (disarm) to system 1 / component 1: answered with a COMMAND_ACK."""
    return mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, confirmation, 0, 0, 0, 0, 0, 0, 0
    ).pack(mav)


def _acks(sock: socket.socket, checker: Signing, wait: float) -> list[int]:
    """The results of the COMMAND_ACKs that arrive within ``wait`` [s] (each checked to be correctly signed)."""
    out: list[int] = []
    deadline = time.monotonic() + wait
    parser = new_parser()
    while time.monotonic() < deadline:
        sock.settimeout(max(0.01, deadline - time.monotonic()))
        try:
            data = sock.recv(65535)
        except TimeoutError:
            break
        for m in parser.parse_buffer(data) or []:
            if m.get_type() == "COMMAND_ACK":
                assert checker.check(bytes(m.get_msgbuf()), 1, 1) is None  # the SITL signs what it sends
                out.append(int(m.result))
    return out


def test_frames_injected_into_the_sitl_that_are_not_correctly_signed_are_dropped_counted_never_obeyed(
    tmp_path: Path,
) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        p = _autopilot(tmp_path, sock.getsockname()[1])
        try:
            port = p.wait_ready()
            to = ("127.0.0.1", port)
            checker = Signing(KEY, wall_timestamp(time.time()))
            mav = new_parser(255, 190)
            ours = Signing(KEY, wall_timestamp(time.time()))  # a key holder (the ground station)
            forger = Signing(hashlib.sha256(b"guess").digest(), wall_timestamp(time.time()))
            sock.sendto(_disarm(mav, 0), to)  # unsigned
            disarm = mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0
            )
            sock.sendto(disarm.pack(mav, force_mavlink1=True), to)
            sock.sendto(forger.sign_packed(_disarm(mav, 0), wall_timestamp(time.time())), to)
            assert _acks(sock, checker, 0.5) == []
            good = ours.sign_packed(_disarm(mav, 0), wall_timestamp(time.time()))
            sock.sendto(good, to)
            assert _acks(sock, checker, 1.0) == [mavlink.MAV_RESULT_ACCEPTED]  # the key holder is obeyed
            sock.sendto(good, to)  # replayed
            old = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)  # a new stream a minute and more ago
            old.signing.secret_key, old.signing.sign_outgoing = KEY, True
            old.signing.timestamp = checker.timestamp - MAX_BEHIND - 500_000
            sock.sendto(_disarm(old, 0), to)
            assert _acks(sock, checker, 0.5) == []
        finally:
            rc = p.stop()
    assert rc == 0
    c = _counters(p)
    assert {k.removeprefix("dropped by signing: "): v for k, v in c.items() if "signing" in k} == {
        "unsigned": 1, "mavlink1": 1, "bad signature": 1, "replayed": 1, "too old": 1,
    }, p.lines[-6:]  # fmt: skip


def test_a_zenoh_config_file_is_applied_and_a_bad_one_is_one_line(tmp_path: Path) -> None:
    from tiltlink.link.errors import LinkError
    from tiltlink.link.zenoh.session import open_session

    locator_port, extra_port = free_tcp_port(), free_tcp_port()
    good = tmp_path / "zenoh.json5"
    good.write_text(
        f'{{ // extra endpoint for a second network\n listen: {{ endpoints: ["tcp/127.0.0.1:{extra_port}"] }} }}'
    )
    opened = open_session(f"tcp/127.0.0.1:{locator_port}", embed_router=True, config_file=str(good))
    try:
        assert opened.router
        for port in (locator_port, extra_port):  # both listen: the file's endpoint and the --connect locator
            with socket.create_connection(("127.0.0.1", port), timeout=2.0):
                pass
    finally:
        opened.session.close()
    bad = tmp_path / "bad.json5"
    bad.write_text("{ listen: { endpoint: [] } }")  # a key Zenoh does not know
    with pytest.raises(LinkError) as exc:
        open_session(f"tcp/127.0.0.1:{locator_port}", config_file=str(bad))
    assert str(bad) in str(exc.value) and "\n" not in str(exc.value) and "endpoint" in str(exc.value)


def test_demo_signing_flies_and_its_log_keeps_no_signature(tmp_path: Path) -> None:
    """``tiltlink demo --output rates --signing``: a fresh key for both sides, the summary's signing line, and the
    recorded wire frames without signature blocks (the spec's logging rule)."""
    import base64
    import json
    import os
    import subprocess
    import sys

    from mcap.reader import make_reader

    log = tmp_path / "demo.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    argv = [sys.executable, "-m", "tiltlink.app.cli", "demo", "--output", "rates", "--signing", "--record", str(log)]
    r = subprocess.run([*argv, "--json"], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["signing"]["accepted"] > 1000 and set(summary["signing"]) == {"accepted"}  # nothing dropped
    assert "signed frames accepted; dropped: none" in r.stdout
    assert "--signing-key" in summary["sitl"]
    frames = 0
    with open(log, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            if channel.topic.startswith("/mavlink/"):
                raw = base64.b64decode(json.loads(message.data)["raw"])
                assert raw[0] != 0xFD or not raw[2] & 0x01, channel.topic  # the signed flag cleared
                frames += 1
    assert frames > 1000
