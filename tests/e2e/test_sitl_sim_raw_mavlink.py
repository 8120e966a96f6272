"""``python -m sitl sim`` end to end, with a raw pymavlink peer playing the autopilot over TCP."""

from __future__ import annotations

import math
import select
import signal
import socket
import struct
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink, mavutil

pytestmark = pytest.mark.e2e  # every test starts `python -m sitl sim`

HB = ROOT / "configs" / "hummingbird.toml"
SIH = ROOT / "configs" / "sih_quadx.toml"
MASS, G, U_MAX = 0.523, 9.81, 3.4  # Table I


def start_sim(spawn: Callable[..., object], *extra: str, config: Path = HB) -> tuple[object, int]:
    args = [sys.executable, "-m", "sitl", "sim", "--config", str(config), "--port", "0", "--max-wall", "60"]
    proc = spawn([*args, *extra])
    port = int(proc.wait_for(r"listening on [\d.]+:(\d+) \(tcp\)").group(1))  # type: ignore[attr-defined]
    return proc, port


def connect(port: int) -> mavutil.mavfile:
    return mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=1, source_component=1)


class Peer:
    """The autopilot side: sends HIL_ACTUATOR_CONTROLS, waits for the simulator's answer."""

    def __init__(self, port: int) -> None:
        self.conn = connect(port)
        self.sensors: list[object] = []
        self.states: list[object] = []
        self.heartbeats: list[object] = []
        self.acks: list[object] = []
        self.order: list[str] = []
        self.raw: list[bytes] = []

    def _record(self, m: object) -> str:
        t = m.get_type()  # type: ignore[attr-defined]
        self.order.append(t)
        if t in ("HIL_SENSOR", "HIL_STATE_QUATERNION"):
            self.raw.append(bytes(m.get_msgbuf()))  # type: ignore[attr-defined]
        sink = {"HIL_SENSOR": self.sensors, "HIL_STATE_QUATERNION": self.states, "HEARTBEAT": self.heartbeats}
        sink.get(t, self.acks if t == "COMMAND_ACK" else []).append(m)
        return t

    def pump(self, timeout: float) -> list[object]:
        """Everything that arrives within timeout [s]."""
        got = []
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            m = self.conn.recv_match(blocking=True, timeout=max(0.01, left))
            if m is not None:
                self._record(m)
                got.append(m)
        return got

    def wait_sensor(self, after_us: int, timeout: float = 5.0) -> object:
        """The next HIL_SENSOR newer than after_us (recording everything on the way)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            m = self.conn.recv_match(blocking=True, timeout=0.5)
            if m is not None and self._record(m) == "HIL_SENSOR" and m.time_usec > after_us:
                return m
        pytest.fail(f"no HIL_SENSOR after {after_us} us")

    def actuate(self, motors: list[float], mode: int = 129) -> None:
        controls = [float(c) for c in motors] + [0.0] * (16 - len(motors))
        self.conn.mav.hil_actuator_controls_send(0, controls, mode, 1)

    def tick(self, motors: list[float], mode: int = 129) -> object:
        """One lockstep round: actuators out, the answering HIL_SENSOR back."""
        last = self.sensors[-1].time_usec if self.sensors else -1
        self.actuate(motors, mode)
        return self.wait_sensor(last)

    def close(self) -> None:
        self.conn.close()


def test_protocol_end_to_end(spawn: Callable[..., object]) -> None:
    proc, port = start_sim(spawn)
    peer = Peer(port)
    try:
        first = peer.wait_sensor(-1)
        assert peer.order[0] == "HIL_SENSOR" and first.time_usec == 0
        assert first.get_srcSystem() == 1 and first.get_srcComponent() == 200
        assert first.zacc == pytest.approx(-G, abs=1e-5) and first.fields_updated == 0x1BFF
        c = 0.45  # 4 * 0.45 * 3.4 N = 6.12 N > m g = 5.13 N: climbs
        n = 1200
        for k in range(1, n + 1):
            s = peer.tick([c] * 4)
            assert s.time_usec == 1000 * k  # exactly one 1 kHz control period per actuator message
        peer.pump(0.2)
        assert len(peer.states) == n + 1  # one ground truth per step by default
        hb = peer.heartbeats
        assert [h.type for h in hb] == [mavlink.MAV_TYPE_QUADROTOR] * 2  # t = 0 s and t = 1 s
        assert hb[0].autopilot == mavlink.MAV_AUTOPILOT_INVALID
        last = peer.states[-1]
        a = (4 * c * U_MAX - MASS * G) / MASS
        t = n * 1e-3
        assert last.time_usec == 1000 * n
        assert last.vz == pytest.approx(-a * t * 100, abs=1.0)  # NED: climbing is negative, cm/s
        assert last.alt == pytest.approx((488.0 + 0.5 * a * t * t) * 1000, abs=2)
        assert last.zacc == pytest.approx(-a * 1000, abs=2)  # mm/s^2, body FRD
        assert list(last.attitude_quaternion) == pytest.approx([1, 0, 0, 0])
        assert peer.sensors[-1].zacc == pytest.approx(-4 * c * U_MAX / MASS, abs=1e-4)  # specific force
        assert peer.sensors[-1].abs_pressure < first.abs_pressure  # higher up
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]
    assert "session end: t = 1.200 s simulated, 1200 actuator messages" in proc.stderr  # type: ignore[attr-defined]


def run_sequence(spawn: Callable[..., object], cmds: np.ndarray) -> list[bytes]:
    proc, port = start_sim(spawn, config=SIH)
    peer = Peer(port)
    try:
        peer.wait_sensor(-1)
        for c in cmds:
            peer.tick(list(c))
        peer.pump(0.1)
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]
    return peer.raw


def test_lockstep_is_deterministic(spawn: Callable[..., object]) -> None:
    rng = np.random.default_rng(11)
    cmds = np.clip(0.55 + 0.15 * rng.standard_normal((400, 4)), 0.0, 1.0)  # lifts off and tumbles a bit
    a = run_sequence(spawn, cmds)
    b = run_sequence(spawn, cmds)
    assert len(a) == 2 * 401
    assert a == b  # bit-identical HIL_SENSOR and HIL_STATE_QUATERNION packets
    assert a[-1] != a[1]


def unknown_packet(msgid: int = 60000) -> bytes:
    payload = b"\x01\x02\x03"
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 7, 1, 1, msgid & 0xFFFF, msgid >> 16)
    return header + payload + b"\x00\x00"


def test_bad_input_is_counted_reported_once_and_harmless(spawn: Callable[..., object]) -> None:
    proc, port = start_sim(spawn)
    peer = Peer(port)
    stranger = mavlink.MAVLink(None, srcSystem=42, srcComponent=1)
    own = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    good = mavlink.MAVLink_hil_actuator_controls_message(0, [0.45] * 16, 129, 1)
    try:
        peer.wait_sensor(-1)
        peer.tick([0.45] * 4)  # the autopilot is system 1 from now on
        for _ in range(2):
            peer.conn.write(b"\x00\x01hello, this is not MAVLink\xff" * 3)
            peer.tick([0.45] * 4)
            peer.conn.write(unknown_packet())
            peer.tick([0.45] * 4)
            peer.tick([float("nan"), float("inf"), float("-inf"), 0.45])
            peer.tick([1.7, -0.4, 0.45, 0.45])
            peer.conn.write(mavlink.MAVLink_attitude_message(0, 0, 0, 0, 0, 0, 0).pack(own))
            # a truncated packet swallows the start of the next one: resend until the step happens
            t_before = peer.sensors[-1].time_usec
            peer.conn.write(good.pack(own)[:20])
            for _ in range(3):
                peer.actuate([0.45] * 4)
                got = [m for m in peer.pump(0.5) if m.get_type() == "HIL_SENSOR"]
                if got:
                    break
            assert peer.sensors[-1].time_usec > t_before
            # a well-formed command from another system must not move the simulation
            t_before = peer.sensors[-1].time_usec
            peer.conn.write(good.pack(stranger))
            assert not [m for m in peer.pump(0.3) if m.get_type() == "HIL_SENSOR"]
            assert peer.sensors[-1].time_usec == t_before
        peer.tick([0.45] * 4)
        for s in peer.states:
            vals = [*s.attitude_quaternion, s.rollspeed, s.pitchspeed, s.yawspeed]
            assert all(math.isfinite(v) for v in vals)
        # the clamped commands were applied: the asymmetric thrust made it lift off and rotate
        assert max(abs(s.pitchspeed) + abs(s.rollspeed) for s in peer.states) > 0.01
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]
    err = proc.stderr  # type: ignore[attr-defined]
    kinds = ["garbage", "unknown_message", "non_finite_command", "out_of_range_command", "wrong_system_id"]
    kinds += ["corrupt", "ignored_message"]
    for kind in kinds:
        assert err.count(f"sitl sim: {kind}: ") == 1, (kind, err)  # reported once
    summary = next(line for line in err.splitlines() if "bad input summary" in line)
    counts = dict(item.split("=") for item in summary.split(": ", 2)[2].split(", "))
    assert int(counts["non_finite_command"]) == 6 and int(counts["out_of_range_command"]) == 4
    assert int(counts["unknown_message"]) == 2 and int(counts["wrong_system_id"]) == 2
    assert int(counts["garbage"]) >= 2 and int(counts["ignored_message"]) == 2


def test_port_taken_is_a_clear_error(spawn: Callable[..., object]) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        port = s.getsockname()[1]
        proc = spawn([sys.executable, "-m", "sitl", "sim", "--config", str(HB), "--port", str(port)])
        assert proc.wait(15) == 2  # type: ignore[attr-defined]
        assert f"port {port}" in proc.stderr and "already in use" in proc.stderr  # type: ignore[attr-defined]


def test_config_error_names_the_key(spawn: Callable[..., object], tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(HB.read_text().replace("[sim]\n", "[sim]\nturbulence = 3\n"))
    proc = spawn([sys.executable, "-m", "sitl", "sim", "--config", str(bad), "--port", "0"])
    assert proc.wait(15) == 2  # type: ignore[attr-defined]
    assert "turbulence" in proc.stderr and str(bad) in proc.stderr  # type: ignore[attr-defined]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signals_stop_cleanly(spawn: Callable[..., object], signum: int) -> None:
    proc, port = start_sim(spawn)
    peer = Peer(port)
    try:
        peer.wait_sensor(-1)
        peer.tick([0.0] * 4)
        proc.signal(signum)  # type: ignore[attr-defined]
        assert proc.wait(10) == 0  # type: ignore[attr-defined]
    finally:
        peer.close()
    assert f"stopping: {signal.Signals(signum).name}" in proc.stderr  # type: ignore[attr-defined]


def test_set_message_interval_for_ground_truth(spawn: Callable[..., object]) -> None:
    proc, port = start_sim(spawn)
    peer = Peer(port)
    try:
        peer.wait_sensor(-1)
        cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        peer.conn.mav.command_long_send(1, 200, cmd, 0, 115, -1, 0, 0, 0, 0, 0)
        peer.tick([0.0] * 4)
        n0 = len(peer.states)
        for _ in range(20):
            peer.tick([0.0] * 4)
        peer.pump(0.1)
        assert len(peer.states) == n0  # switched off
        peer.conn.mav.command_long_send(1, 200, cmd, 0, 115, 5000, 0, 0, 0, 0, 0)
        for _ in range(20):
            peer.tick([0.0] * 4)
        peer.pump(0.1)
        assert len(peer.states) - n0 == 4  # every 5 ms
        peer.conn.mav.command_long_send(1, 200, cmd, 0, 33, 5000, 0, 0, 0, 0, 0)
        peer.tick([0.0] * 4)
        peer.pump(0.1)
        assert [a.result for a in peer.acks] == [mavlink.MAV_RESULT_ACCEPTED] * 2 + [mavlink.MAV_RESULT_FAILED]
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]


def test_realtime_holds_the_last_command_and_duration_ends_it(spawn: Callable[..., object]) -> None:
    proc, port = start_sim(spawn, "--realtime", "--speed", "4", "--duration", "0.5", "--rate", "250")
    peer = Peer(port)
    try:
        peer.wait_sensor(-1)
        peer.actuate([0.45] * 4)  # one command only: held for the rest of the run
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and proc.popen.poll() is None:  # type: ignore[attr-defined]
            peer.pump(0.1)
        peer.pump(0.1)
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]
    times = [s.time_usec for s in peer.sensors]
    assert times[-1] == 500_000 and np.all(np.diff(times) == 4000)
    assert peer.states[-1].alt > 488_000 + 100  # climbed on the held command
    assert "--duration 0.5 s simulated" in proc.stderr  # type: ignore[attr-defined]


def test_disarmed_controls_keep_rotors_stopped(spawn: Callable[..., object]) -> None:
    proc, port = start_sim(spawn, "--duration", "0.2")
    peer = Peer(port)
    try:
        peer.wait_sensor(-1)
        for _ in range(200):
            peer.tick([0.9] * 4, mode=1)  # mode without the armed flag
        peer.pump(0.1)
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]
    assert peer.states[-1].alt == 488_000 and peer.sensors[-1].zacc == pytest.approx(-G, abs=1e-5)
    assert "without the armed flag" in proc.stderr  # type: ignore[attr-defined]


def test_keep_listening_serves_a_fresh_vehicle(spawn: Callable[..., object]) -> None:
    proc, port = start_sim(spawn, "--keep-listening")
    for _ in range(2):
        peer = Peer(port)
        try:
            first = peer.wait_sensor(-1)
            assert first.time_usec == 0
            for _ in range(50):
                peer.tick([0.5] * 4)
        finally:
            peer.close()
        proc.wait_for(r"session end: t = 0\.050 s")  # type: ignore[attr-defined]
    assert proc.popen.poll() is None  # type: ignore[attr-defined]
    proc.signal(signal.SIGTERM)  # type: ignore[attr-defined]
    assert proc.wait(10) == 0  # type: ignore[attr-defined]


def test_second_client_is_refused_while_lockstep_runs_flat_out(spawn: Callable[..., object]) -> None:
    """The lockstep spin (answers read without select) still checks the listener (every 0.1 s)."""
    proc, port = start_sim(spawn)
    peer = Peer(port)
    try:
        peer.wait_sensor(-1)
        with socket.create_connection(("127.0.0.1", port), timeout=5) as other:
            deadline = time.monotonic() + 5.0
            while not select.select([other], [], [], 0.0)[0]:
                assert time.monotonic() < deadline, "the second client was never refused"
                peer.tick([0.0] * 4)
            assert other.recv(100) == b""
        proc.wait_for("refused a second client")  # type: ignore[attr-defined]
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]


def test_second_client_is_refused_while_one_is_served(spawn: Callable[..., object]) -> None:
    proc, port = start_sim(spawn)
    peer = Peer(port)
    try:
        peer.wait_sensor(-1)
        with socket.create_connection(("127.0.0.1", port), timeout=5) as other:
            other.settimeout(5)
            assert other.recv(100) == b""  # closed by the simulator without a word
        proc.wait_for("refused a second client")  # type: ignore[attr-defined]
        assert peer.tick([0.0] * 4).time_usec == 1000  # the first client is still served
    finally:
        peer.close()
    assert proc.wait(10) == 0  # type: ignore[attr-defined]
