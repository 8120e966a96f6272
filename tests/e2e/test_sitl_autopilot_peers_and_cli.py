"""End to end: ``python -m sitl autopilot`` as a MAVLink peer meets it: hostile input survived and reported once,
TIMESYNC and AUTOPILOT_VERSION, the peer learned from its first packet, the command line's failsafe choice and
bad config, a silent lockstep client meeting the failsafe, pymavlink's mavutil seeing a PX4 vehicle, the real-time
handshake at 50 Hz."""

from __future__ import annotations

import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.harness.autopilot_process import HOVER, SIH, AutopilotProcess, arm_offboard, last_of
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

pytestmark = pytest.mark.e2e  # every test starts `python -m sitl autopilot`


@pytest.fixture
def ap() -> Iterator[AutopilotProcess]:
    a = AutopilotProcess()
    try:
        yield a
    finally:
        a.stop()


def test_hostile_input_is_survived_and_reported_once(ap: AutopilotProcess) -> None:
    ap.raw(b"\x00\xff garbage \xfd\x09")
    ap.raw(os.urandom(300))
    good = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(ap.enc)
    ap.raw(good[:-4])  # truncated
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    ap.raw(bytes(bad_crc))
    ap.fly(0.3, ap.nan_setpoint)
    ap.fly(0.1, lambda: ap.rates(target=42), ticks=False)
    inf_sp = lambda: ap.enc.set_attitude_target_send(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, math.inf)  # noqa: E731
    ap.fly(0.1, inf_sp)
    ap.enc.set_position_target_local_ned_send(0, 1, 1, 7, 0xFF8, 0, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0)  # frame 7: refused
    hb = ap.heartbeat_now()
    assert hb.system_status == 3
    assert ap.command(400, 1) == 0
    msgs = ap.fly(0.2, ap.rates)
    aq = last_of(msgs, "ATTITUDE_QUATERNION")
    assert all(math.isfinite(x) for x in (aq.q1, aq.q2, aq.q3, aq.q4, aq.rollspeed))
    err = ap.stop()
    assert err.count("non-finite setpoint rejected (") == 1
    assert err.count("message for another system or component (") == 1
    assert "bad data" in err
    assert "SET_POSITION_TARGET_LOCAL_NED coordinate frame 7 unsupported" in err
    m = re.search(r"non-finite setpoint rejected: (\d+)", err)
    assert m and int(m.group(1)) == 75 + 25
    assert ap.proc.returncode == 0


def test_timesync_autopilot_version_and_peer_learning(ap: AutopilotProcess) -> None:
    ap.enc.timesync_send(0, 123456789)
    ts = ap.wait_for(lambda m: m.get_type() == "TIMESYNC")
    assert ts.ts1 == 123456789 and ts.tc1 >= 0
    assert ap.command(512, 148) == 0
    ver = ap.wait_for(lambda m: m.get_type() == "AUTOPILOT_VERSION")
    assert ver.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    assert not ver.capabilities & 1024  # SET_ACTUATOR_TARGET: not with px4-1.14
    assert (ver.flight_sw_version >> 16) & 0xFF == 14


def test_peer_is_learned_from_the_first_packet() -> None:
    """A client on a port the autopilot was not told about gets the answers once it has spoken."""
    ap = AutopilotProcess()
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        other.bind(("127.0.0.1", 0))
        enc = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        other.sendto(mavlink.MAVLink_command_long_message(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0).pack(enc), ap.addr)
        dec = mavlink.MAVLink(None)
        other.settimeout(3.0)
        ack = None
        while ack is None:
            for msg in dec.parse_buffer(other.recv(65535)) or []:
                if msg.get_type() == "COMMAND_ACK":
                    ack = msg
        assert ack.command == 31999 and ack.result == 3
        assert ack.target_system == 255 and ack.target_component == 190
    finally:
        other.close()
        ap.stop()


def test_failsafe_choice_from_the_command_line() -> None:
    ap = AutopilotProcess("--failsafe", "land", "--of-loss-t", "0.5")
    try:
        arm_offboard(ap, ap.rates)
        ap.fly(1.0, lambda: ap.rates(thrust=HOVER * 1.3))
        # COM_OF_LOSS_T 0.5 s + the 1 s switch delay, in simulated time. The state is asked for (REQUEST_MESSAGE
        # does not move the lockstep clock) rather than read from the stream: the SITL also sends a HEARTBEAT
        # every wall second, so the last one in the stream was taken at a simulated time that depends on load.
        ap.fly(1.3, ap.nan_setpoint)
        hb = ap.heartbeat_now()
        assert (hb.base_mode, hb.custom_mode, hb.system_status) == (129, 0x00060000, 4)  # still OFFBOARD
        ap.fly(0.4, ap.nan_setpoint)
        hb = ap.heartbeat_now()
        assert (hb.base_mode, hb.custom_mode, hb.system_status) == (157, 0x06040000, 5)  # AUTO.LAND, in failsafe
    finally:
        ap.stop()


def test_bad_config_is_reported_not_a_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle]\nmass = -1\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, "-m", "sitl", "autopilot", "--config", str(bad), "--port", "0"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=30)  # fmt: skip
    assert out.returncode == 2
    assert "bad.toml" in out.stderr and "Traceback" not in out.stderr


def test_lockstep_idle_lets_a_silent_client_meet_the_failsafe() -> None:
    ap = AutopilotProcess("--lockstep-idle", "0.2", "--of-loss-t", "0.3", "--max-wall", "60")
    try:
        arm_offboard(ap, ap.rates)
        ap.fly(1.0, lambda: ap.rates(thrust=HOVER * 1.3))
        ap.inbox.clear()
        # the client goes silent: the clock runs on by itself, the loss is detected, RTL takes over
        hb = ap.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == 0x05040000, timeout=10.0)
        assert hb.base_mode == 157 and hb.system_status == 5
    finally:
        ap.stop()


def test_pymavlink_mavutil_sees_a_px4_vehicle() -> None:
    """A standard tool's view: mavutil's PX4 mode names, set_mode_px4 and its arming helpers."""
    from tiltlink.wire.mavlink import mavutil

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [sys.executable, "-m", "sitl", "autopilot", "--config", str(SIH), "--port", "0",
           "--peer", f"127.0.0.1:{port}", "--lockstep", "--max-wall", "60"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.DEVNULL)
    try:
        hb = conn.wait_heartbeat(timeout=10)
        assert hb is not None and conn.target_system == 1
        assert conn.flightmode == "LOITER"

        def heartbeat() -> Any:
            conn.mav.command_long_send(1, 1, 512, 0, 0, 0, 0, 0, 0, 0, 0)
            return conn.recv_match(type="HEARTBEAT", blocking=True, timeout=5)

        conn.set_mode_px4("POSCTL", None, None)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack.command == 176 and ack.result == 0
        assert heartbeat() is not None and conn.flightmode == "POSCTL"
        conn.arducopter_arm()
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
        assert ack.command == 400 and ack.result == 0
        assert heartbeat() is not None and conn.motors_armed()
        conn.arducopter_disarm()
        assert conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5).result == 0
        assert heartbeat() is not None and not conn.motors_armed()
    finally:
        conn.close()
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGTERM)
            proc.wait(timeout=5)


def test_real_time_handshake_at_50_hz() -> None:
    """Real time (no --lockstep), as observed on PX4: body-rate setpoints at 50 Hz for 1.2 s, then OFFBOARD
    and arm are accepted; the clock runs by itself (only its order is checked) and --max-wall ends it."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    cmd = [sys.executable, "-m", "sitl", "autopilot", "--config", str(SIH), "--port", "0",
           "--peer", f"127.0.0.1:{sock.getsockname()[1]}", "--max-wall", "4"]  # fmt: skip
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stderr is not None
        ready = re.search(r"ready port=(\d+) .* realtime", proc.stderr.readline())
        assert ready
        addr = ("127.0.0.1", int(ready.group(1)))
        enc = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        dec = mavlink.MAVLink(None)
        sock.settimeout(0.0)
        acks: dict[int, int] = {}
        heartbeats: list[Any] = []
        stamps: list[int] = []

        def pump(seconds: float) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                sp = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.3)
                sock.sendto(sp.pack(enc), addr)
                time.sleep(0.02)
                while True:
                    try:
                        data = sock.recv(65535)
                    except BlockingIOError:
                        break
                    for m in dec.parse_buffer(data) or []:
                        if m.get_type() == "COMMAND_ACK":
                            acks[m.command] = m.result
                        elif m.get_type() == "HEARTBEAT":
                            heartbeats.append(m)
                        elif m.get_type() == "ATTITUDE":
                            stamps.append(m.time_boot_ms)

        pump(1.2)
        sock.sendto(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0).pack(enc), addr)
        pump(0.2)
        sock.sendto(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(enc), addr)
        pump(0.2)
        assert acks == {176: 0, 400: 0}
        heartbeats.clear()
        pump(1.1)
        assert heartbeats and (heartbeats[-1].base_mode, heartbeats[-1].custom_mode) == (129, 0x00060000)
        assert heartbeats[-1].system_status == 4
        assert len(stamps) > 20 and stamps == sorted(stamps)
        assert proc.wait(timeout=20) == 0  # --max-wall
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGTERM)
            proc.wait(timeout=5)
        sock.close()
