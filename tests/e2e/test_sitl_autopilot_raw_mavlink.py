"""End to end: ``python -m sitl autopilot --lockstep`` against a raw pymavlink client over UDP.

Each test starts its own autopilot on a free port (``--port 0``), points it at the client's socket, and stops
it by PID in teardown. Lockstep: the simulated clock moves 4 ms per setpoint, so nothing here depends on the
machine's speed; the client keeps in step by waiting for the ATTITUDE stamp of the period it just paid for.
"""

from __future__ import annotations

import math
import os
import re
import select
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

pytestmark = pytest.mark.e2e  # every test starts `python -m sitl autopilot`

SIH = ROOT / "configs" / "sih_quadx.toml"
PERIOD = 0.004  # default --rate 250 Hz
HOVER = 1.0 * 9.81 / (4 * 5.0)  # SIH quad-x: m g / (n u_max)


class Autopilot:
    """A running ``python -m sitl autopilot`` and a UDP client talking to it."""

    def __init__(self, *extra: str) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.sock.bind(("127.0.0.1", 0))
        client_port = self.sock.getsockname()[1]
        cmd = [sys.executable, "-m", "sitl", "autopilot", "--config", str(SIH), "--port", "0",
               "--peer", f"127.0.0.1:{client_port}", "--lockstep", *extra]  # fmt: skip
        env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True)
        assert self.proc.stderr is not None
        line = self.proc.stderr.readline()
        m = re.search(r"ready port=(\d+)", line)
        assert m, f"autopilot did not start: {line!r}"
        self.addr = ("127.0.0.1", int(m.group(1)))
        self.enc = mavlink.MAVLink(self, srcSystem=255, srcComponent=190)
        self.dec = mavlink.MAVLink(None)
        self.dec.robust_parsing = True
        self.inbox: list[Any] = []
        self.last_ms = -1
        self.tick_count = 0
        self.t0_ms: int | None = None
        self.last_pos: Any = None

    # pymavlink file interface
    def write(self, buf: bytes) -> None:
        self.sock.sendto(buf, self.addr)

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.addr)

    def stop(self) -> str:
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=5)
        self.sock.close()
        assert self.proc.stderr is not None
        return self.proc.stderr.read()

    # receiving
    def poll(self, timeout: float = 0.0) -> list[Any]:
        got: list[Any] = []
        end = time.monotonic() + timeout
        while True:
            r, _, _ = select.select([self.sock], [], [], max(0.0, end - time.monotonic()))
            if not r:
                break
            data = self.sock.recv(65535)
            for msg in self.dec.parse_buffer(data) or []:
                if msg.get_type() == "ATTITUDE":
                    self.last_ms = msg.time_boot_ms
                elif msg.get_type() == "LOCAL_POSITION_NED":
                    self.last_pos = msg
                got.append(msg)
            end = min(end, time.monotonic() + 0.0)  # keep draining what is already there
        self.inbox.extend(got)
        return got

    def wait_for(self, pred: Callable[[Any], bool], timeout: float = 3.0) -> Any:
        end = time.monotonic() + timeout
        for msg in self.inbox:
            if pred(msg):
                self.inbox.remove(msg)
                return msg
        while time.monotonic() < end:
            for msg in self.poll(0.05):
                if pred(msg):
                    self.inbox.remove(msg)
                    return msg
        raise AssertionError("timed out waiting for a message")

    def clear(self) -> None:
        self.poll(0.0)
        self.inbox.clear()

    # commands
    def command(self, cmd: int, *params: float, target: int = 1, wait: bool = True) -> int | None:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.inbox = [m for m in self.inbox if m.get_type() != "COMMAND_ACK"]
        self.enc.command_long_send(target, 1, cmd, 0, *p)
        if not wait:
            return None
        ack = self.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)
        return int(ack.result)

    def heartbeat_now(self) -> Any:
        self.inbox = [m for m in self.inbox if m.get_type() != "HEARTBEAT"]
        assert self.command(512, 0) == 0  # REQUEST_MESSAGE(HEARTBEAT)
        return self.wait_for(lambda m: m.get_type() == "HEARTBEAT")

    # lockstep flying
    def fly(self, seconds: float, setpoint: Callable[[], None], ticks: bool = True) -> list[Any]:
        """Send one setpoint per control period for ``seconds`` of simulated time; returns the telemetry.

        ``ticks`` False: setpoints that do not move the clock (not addressed to this vehicle).
        """
        if self.t0_ms is None:
            self.heartbeat_now()
        n = round(seconds / PERIOD)
        got: list[Any] = []
        for k in range(n):
            setpoint()
            if not ticks:
                continue
            self.tick_count += 1
            if k % 20 == 19 or k == n - 1:
                goal = int(self.tick_count * PERIOD * 1000) - 10  # ATTITUDE at 100 Hz
                end = time.monotonic() + 5.0
                while self.last_ms < goal:
                    got += self.poll(0.05)
                    assert time.monotonic() < end, "autopilot fell out of lockstep"
        got += self.poll(0.02)
        self.inbox = [m for m in self.inbox if m.get_type() in ("COMMAND_ACK", "STATUSTEXT", "HEARTBEAT")]
        return got

    def rates(self, r: tuple[float, float, float] = (0.0, 0.0, 0.0), thrust: float = HOVER, **kw: Any) -> None:
        self.enc.set_attitude_target_send(0, kw.get("target", 1), 1, 128, [1, 0, 0, 0], *r, thrust)

    def attitude(self, q: list[float], thrust: float = HOVER) -> None:
        self.enc.set_attitude_target_send(0, 1, 1, 7, q, 0.0, 0.0, 0.0, thrust)

    def nan_setpoint(self) -> None:
        self.enc.set_attitude_target_send(0, 1, 1, 128, [1, 0, 0, 0], math.nan, 0.0, 0.0, 0.5)

    def actuators(self, controls: list[float]) -> None:
        self.enc.set_actuator_control_target_send(0, 0, 1, 1, [*controls, 0, 0, 0, 0])


@pytest.fixture
def ap() -> Iterator[Autopilot]:
    a = Autopilot()
    try:
        yield a
    finally:
        a.stop()


def _last(msgs: list[Any], mtype: str) -> Any:
    found = [m for m in msgs if m.get_type() == mtype]
    assert found, f"no {mtype} received"
    return found[-1]


def test_at_rest_heartbeat_and_streams(ap: Autopilot) -> None:
    hb = ap.wait_for(lambda m: m.get_type() == "HEARTBEAT")
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status) == (2, 12, 29, 0x03040000, 3)
    assert hb.mavlink_version == 3
    msgs = ap.fly(0.2, ap.nan_setpoint)
    ext = _last(msgs, "EXTENDED_SYS_STATE")
    assert ext.landed_state == 1
    imu = _last(msgs, "HIGHRES_IMU")
    assert imu.fields_updated == 63 and imu.zacc == pytest.approx(-9.81, abs=0.05)
    odo = _last(msgs, "ODOMETRY")
    assert (odo.frame_id, odo.child_frame_id) == (1, 1)
    aq = _last(msgs, "ATTITUDE_QUATERNION")
    assert list(aq.repr_offset_q) == [0, 0, 0, 0] and aq.q1 == pytest.approx(1.0)


def test_full_offboard_handshake_loss_failsafe_disarm(ap: Autopilot) -> None:
    # OFFBOARD without setpoints while disarmed: accepted, but not ready; arming refused with a reason
    assert ap.command(176, 1, 6, 0) == 0
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (1, 0x00060000, 0)
    assert ap.command(400, 1) == 1
    text = ap.wait_for(lambda m: m.get_type() == "STATUSTEXT")
    assert "Arming denied" in text.text
    # stream body-rate setpoints for 1.2 s, then OFFBOARD and arm
    ap.fly(1.2, ap.rates)
    assert ap.command(176, 1, 6, 0) == 0
    assert ap.command(400, 1) == 0
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (129, 0x00060000, 4)
    # fly: climb, then hover
    ap.fly(0.8, lambda: ap.rates(thrust=HOVER * 1.3))
    msgs = ap.fly(0.5, ap.rates)
    pos = _last(msgs, "LOCAL_POSITION_NED")
    assert pos.z < -0.3  # NED: up is negative z
    assert _last(msgs, "EXTENDED_SYS_STATE").landed_state == 2
    # setpoint loss: keep the lockstep clock going with setpoints that are no proof of life (NaN)
    ap.inbox.clear()
    msgs = ap.fly(2.3, ap.nan_setpoint)  # PX4 switches ~2 s after the last setpoint (COM_OF_LOSS_T 1 s + 1 s)
    assert any(m.get_type() == "STATUSTEXT" and "Failsafe" in m.text for m in msgs + ap.inbox)
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (157, 0x05040000, 5)
    # RTL: already above the launch point, so it lands and disarms 2 s after touchdown
    landed_and_disarmed = False
    for _ in range(12):
        msgs = ap.fly(1.0, ap.nan_setpoint)
        hbs = [m for m in msgs if m.get_type() == "HEARTBEAT"]
        if hbs and not hbs[-1].base_mode & 128:
            landed_and_disarmed = True
            break
    assert landed_and_disarmed
    assert _last(msgs, "EXTENDED_SYS_STATE").landed_state == 1
    assert abs(_last(msgs, "LOCAL_POSITION_NED").z) < 0.01


def test_command_acks_as_px4(ap: Autopilot) -> None:
    assert ap.command(31999) == 3  # unknown: UNSUPPORTED
    assert ap.command(511, 9999, 1000) == 4  # SET_MESSAGE_INTERVAL, unknown id: FAILED
    assert ap.command(511, 31, 1000) == 0  # ATTITUDE_QUATERNION at 1 kHz: ACCEPTED
    assert ap.command(176, 1, 3, 0) == 0  # POSCTL
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode) == (81, 0x00030000)
    assert ap.command(176, 1, 4, 3) == 0  # AUTO.LOITER
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (29, 0x03040000, 3)
    assert ap.command(176, 1, 1, 0) == 1  # MANUAL: this SITL cannot fly it
    assert ap.command(512, 9999) == 4  # REQUEST_MESSAGE of something not streamed
    # arm addressed to system 77: no ACK, nothing happens
    ap.command(400, 1, target=77, wait=False)
    time.sleep(0.3)
    assert not [m for m in ap.poll(0.1) if m.get_type() == "COMMAND_ACK"]
    assert not ap.heartbeat_now().base_mode & 128
    # arm in AUTO.LOITER on the ground, then disarm
    assert ap.command(400, 1) == 0
    assert ap.heartbeat_now().base_mode == 29 + 128
    assert ap.command(400, 0) == 0
    assert ap.heartbeat_now().base_mode == 29


def test_offboard_rejected_without_stream_while_armed(ap: Autopilot) -> None:
    assert ap.command(400, 1) == 0  # armed in AUTO.LOITER
    assert ap.command(176, 1, 6, 0) == 1  # no setpoints: TEMPORARILY_REJECTED
    assert ap.heartbeat_now().custom_mode == 0x03040000
    # setpoints that are NaN are no proof of life either
    ap.fly(0.2, ap.nan_setpoint)
    assert ap.command(176, 1, 6, 0) == 1
    ap.fly(0.2, ap.rates)
    assert ap.command(176, 1, 6, 0) == 0
    # the SET_MODE message maps to the same command
    assert ap.command(400, 0) == 0
    ap.enc.set_mode_send(1, 1, 0x03040000)
    ack = ap.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 176)
    assert ack.result == 0
    assert ap.heartbeat_now().custom_mode == 0x03040000


def _rate(msgs: list[Any], mtype: str, stamp: str = "time_boot_ms", scale: float = 1e-3) -> float:
    ts = [getattr(m, stamp) * scale for m in msgs if m.get_type() == mtype]
    if len(ts) < 2:
        return 0.0
    return (len(ts) - 1) / (ts[-1] - ts[0])


def test_message_intervals_measured_as_rates(ap: Autopilot) -> None:
    msgs = ap.fly(2.0, ap.nan_setpoint)
    assert _rate(msgs, "ATTITUDE") == pytest.approx(100.0, rel=0.03)
    assert _rate(msgs, "ATTITUDE_QUATERNION") == pytest.approx(50.0, rel=0.03)
    assert _rate(msgs, "HIGHRES_IMU", "time_usec", 1e-6) == pytest.approx(50.0, rel=0.03)
    assert _rate(msgs, "LOCAL_POSITION_NED") == pytest.approx(30.0, rel=0.05)
    assert _rate(msgs, "ODOMETRY", "time_usec", 1e-6) == pytest.approx(30.0, rel=0.05)
    assert len([m for m in msgs if m.get_type() == "EXTENDED_SYS_STATE"]) in (10, 11)
    assert ap.command(511, 31, 1000) == 0  # ATTITUDE_QUATERNION 1 kHz (= the physics rate)
    assert ap.command(511, 32, -1) == 0  # LOCAL_POSITION_NED off
    assert ap.command(511, 105, 100) == 0  # HIGHRES_IMU at 10 kHz: clamped to the physics rate
    msgs = ap.fly(1.0, ap.nan_setpoint)
    assert _rate(msgs, "ATTITUDE_QUATERNION") == pytest.approx(1000.0, rel=0.03)
    assert _rate(msgs, "HIGHRES_IMU", "time_usec", 1e-6) == pytest.approx(1000.0, rel=0.03)
    assert not [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    assert ap.command(510, 105) == 0  # GET_MESSAGE_INTERVAL
    mi = ap.wait_for(lambda m: m.get_type() == "MESSAGE_INTERVAL" and m.message_id == 105)
    assert mi.interval_us == 1000
    assert ap.command(512, 244, 32) == 0  # REQUEST_MESSAGE(MESSAGE_INTERVAL, LOCAL_POSITION_NED)
    mi = ap.wait_for(lambda m: m.get_type() == "MESSAGE_INTERVAL" and m.message_id == 32)
    assert mi.interval_us == -1
    assert ap.command(511, 31, 0) == 0  # back to the default
    msgs = ap.fly(1.0, ap.nan_setpoint)
    assert _rate(msgs, "ATTITUDE_QUATERNION") == pytest.approx(50.0, rel=0.05)


def _arm_offboard(ap: Autopilot, setpoint: Callable[[], None]) -> None:
    ap.fly(0.3, setpoint)
    assert ap.command(176, 1, 6, 0) == 0
    assert ap.command(400, 1) == 0


def test_px4_1_14_ignores_actuator_control_target(ap: Autopilot) -> None:
    ap.fly(0.5, lambda: ap.actuators([0, 0, 0, 0.7]))
    assert ap.command(176, 1, 6, 0) == 0  # disarmed: selectable ...
    assert ap.command(400, 1) == 1  # ... but 139 was no proof of life
    assert ap.heartbeat_now().system_status == 0


def test_px4_1_13_accepts_actuator_control_target() -> None:
    ap = Autopilot("--profile", "px4-1.13")
    try:
        _arm_offboard(ap, lambda: ap.actuators([0, 0, 0, 0.7]))
        msgs = ap.fly(1.0, lambda: ap.actuators([0, 0, 0, 0.7]))
        assert _last(msgs, "LOCAL_POSITION_NED").z < -0.5
        # a pure roll command rolls right (FRD +x)
        msgs = ap.fly(0.2, lambda: ap.actuators([0.05, 0, 0, 0.6]))
        assert _last(msgs, "ATTITUDE").rollspeed > 0.3
    finally:
        ap.stop()


def test_hover_held_by_body_rate_setpoints(ap: Autopilot) -> None:
    """Zero body rates and a thrust from a client-side altitude PD on LOCAL_POSITION_NED hold a hover."""
    _arm_offboard(ap, ap.rates)
    z_sp = -2.0

    def hold() -> None:
        z, vz = ap.last_pos.z, ap.last_pos.vz
        ap.rates(thrust=min(max(HOVER * (1.0 + 0.4 * (z - z_sp) + 0.25 * vz), 0.0), 1.0))

    msgs = ap.fly(5.0, hold)
    pos = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    last_second = pos[-30:]
    assert all(abs(m.z - z_sp) < 0.05 for m in last_second)
    assert all(abs(m.x) < 0.01 and abs(m.y) < 0.01 for m in pos)
    att = [m for m in msgs if m.get_type() == "ATTITUDE"]
    assert max(abs(m.roll) + abs(m.pitch) for m in att) < 0.01
    # a yaw-rate setpoint is tracked by the rate loop, without losing the hover
    msgs = ap.fly(1.5, lambda: ap.enc.set_attitude_target_send(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0.5, HOVER))
    assert _last(msgs, "ATTITUDE").yawspeed == pytest.approx(0.5, abs=0.05)
    assert _last(msgs, "LOCAL_POSITION_NED").z < -1.5


def test_attitude_setpoint_branch(ap: Autopilot) -> None:
    _arm_offboard(ap, ap.rates)
    ap.fly(1.0, lambda: ap.rates(thrust=HOVER * 1.3))
    roll = math.radians(10.0)
    q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
    msgs = ap.fly(1.5, lambda: ap.attitude(q, thrust=HOVER / math.cos(roll)))
    att = _last(msgs, "ATTITUDE")
    assert att.roll == pytest.approx(roll, abs=math.radians(1.0))
    assert abs(att.pitch) < math.radians(1.0)
    assert _last(msgs, "LOCAL_POSITION_NED").vy > 0.3  # rolled right: drifts east (NED +y)


def test_hostile_input_is_survived_and_reported_once(ap: Autopilot) -> None:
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
    aq = _last(msgs, "ATTITUDE_QUATERNION")
    assert all(math.isfinite(x) for x in (aq.q1, aq.q2, aq.q3, aq.q4, aq.rollspeed))
    err = ap.stop()
    assert err.count("non-finite setpoint rejected (") == 1
    assert err.count("message for another system or component (") == 1
    assert "bad data" in err
    assert "SET_POSITION_TARGET_LOCAL_NED coordinate frame 7 unsupported" in err
    m = re.search(r"non-finite setpoint rejected: (\d+)", err)
    assert m and int(m.group(1)) == 75 + 25
    assert ap.proc.returncode == 0


def test_timesync_autopilot_version_and_peer_learning(ap: Autopilot) -> None:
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
    ap = Autopilot()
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
    ap = Autopilot("--failsafe", "land", "--of-loss-t", "0.5")
    try:
        _arm_offboard(ap, ap.rates)
        ap.fly(1.0, lambda: ap.rates(thrust=HOVER * 1.3))
        msgs = ap.fly(1.7, ap.nan_setpoint)  # COM_OF_LOSS_T 0.5 s + the 1 s switch delay
        hb = [m for m in msgs if m.get_type() == "HEARTBEAT"] or [ap.heartbeat_now()]
        assert (hb[-1].base_mode, hb[-1].custom_mode, hb[-1].system_status) == (157, 0x06040000, 5)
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
    ap = Autopilot("--lockstep-idle", "0.2", "--of-loss-t", "0.3", "--max-wall", "60")
    try:
        _arm_offboard(ap, ap.rates)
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
