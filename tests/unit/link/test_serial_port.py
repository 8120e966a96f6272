"""Serial links on a pseudo-terminal pair, in process: the connection strings, the exclusive open, the MAVLink
transport and the XRCE agent's framed port over a pty, a port that goes away (hang-up) and comes back under the
same name (a symlink, as /dev/serial/by-id/ names are), and the bandwidth budget refusing what cannot fit."""

from __future__ import annotations

import os
import select
import tty
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tiltlink.control.config import load_config
from tiltlink.link.errors import BadAddress, LinkError, PeerLost
from tiltlink.link.factory import make_link
from tiltlink.link.mavlink.transport import Link
from tiltlink.link.serial_budget import MAX_LOAD, PX4_ONBOARD_STREAMS, mavlink_budget, xrce_budget
from tiltlink.link.serial_port import FramedSerialPort, SerialEndpoint, SerialPort, parse_serial
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.xrce.serial_framing import AGENT_ADDRESS, CLIENT_ADDRESS, FrameDecoder, encode_frame

ROOT = Path(__file__).resolve().parents[3]


class Pty:
    """A pty pair whose slave is reached through the symlink ``link`` (as a by-id name); ``replug`` makes a new
    pair under the same name (the old master closes: its slave hangs up)."""

    def __init__(self, link: Path) -> None:
        self.link = link
        self.master, self.slave = -1, -1
        self.replug()

    def replug(self) -> None:
        self.close()
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        if self.link.is_symlink():
            self.link.unlink()
        self.link.symlink_to(os.ttyname(self.slave))

    def read(self, timeout: float = 1.0) -> bytes:
        r, _, _ = select.select([self.master], [], [], timeout)
        return os.read(self.master, 65536) if r else b""

    def close(self) -> None:
        for fd in (self.master, self.slave):
            if fd >= 0:
                os.close(fd)
        self.master = self.slave = -1


@pytest.fixture
def pty(tmp_path: Path) -> Iterator[Pty]:
    p = Pty(tmp_path / "ttyPX4")
    yield p
    p.close()


def test_connection_strings() -> None:
    assert parse_serial("/dev/ttyACM0") == SerialEndpoint("/dev/ttyACM0", 921600, False)
    assert parse_serial("/dev/ttyAMA0:57600:crtscts") == SerialEndpoint("/dev/ttyAMA0", 57600, True)
    by_path = "/dev/serial/by-path/pci-0000:00:14.0-usb-0:2:1.0"
    assert parse_serial(f"{by_path}:115200").path == by_path
    for bad in ("", ":921600", "/dev/ttyACM0:12345"):
        with pytest.raises(BadAddress):
            parse_serial(bad)


def test_a_second_opener_is_refused_with_one_line(pty: Pty) -> None:
    first = SerialPort(parse_serial(str(pty.link)))
    first.open()
    try:
        with pytest.raises(LinkError) as info:
            SerialPort(parse_serial(str(pty.link))).open()
        assert "in use by another program" in str(info.value) and "\n" not in str(info.value)
    finally:
        first.close()


def test_missing_device_and_not_a_tty(tmp_path: Path) -> None:
    with pytest.raises(LinkError, match="no such device"):
        SerialPort(parse_serial(str(tmp_path / "nothing"))).open(timeout=0.1)
    plain = tmp_path / "file"
    plain.write_bytes(b"")
    with pytest.raises(LinkError, match="not a serial device"):
        SerialPort(parse_serial(str(plain))).open()


def _heartbeat(seq: int = 0) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.seq = seq
    return mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mav)


def _poll(link: Link, tries: int = 20) -> list:
    for _ in range(tries):
        got = link.poll(0.05)
        if got:
            return got
    return []


def test_over_a_serial_line_every_frame_of_the_vehicle_is_proof_of_life(pty: Pty) -> None:
    """PX4 sends HEARTBEAT at 1 Hz: with only heartbeats counted, a --peer-timeout of 0.5 s ended every serial
    flight as a lost peer half a second after a heartbeat. Once the vehicle's heartbeat came, any of its frames
    counts, as over UDP once the address is locked; before it, other frames do not."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    attitude = mavlink.MAVLink_attitude_quaternion_message(0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0).pack(mav)
    link = Link(f"serial:{pty.link}:921600")
    link.open(timeout=1.0)
    try:
        os.write(pty.master, attitude)
        assert [m.get_type() for m in _poll(link)] == ["ATTITUDE_QUATERNION"]
        assert link.last_heartbeat == 0.0, "no heartbeat yet: not the vehicle's proof of life"
        os.write(pty.master, _heartbeat())
        assert [m.get_type() for m in _poll(link)] == ["HEARTBEAT"]
        link.last_heartbeat = 1.0  # long ago
        os.write(pty.master, attitude)
        assert [m.get_type() for m in _poll(link)] == ["ATTITUDE_QUATERNION"]
        assert link.last_heartbeat > 1.0
    finally:
        link.close()


def test_mavlink_over_a_pty_goes_away_and_comes_back(pty: Pty) -> None:
    link = Link(f"serial:{pty.link}:921600")
    link.open(timeout=1.0)
    try:
        hb = _heartbeat()
        os.write(pty.master, hb[:7])  # a frame split across reads is carried over, as over TCP
        assert link.poll(0.05) == []
        os.write(pty.master, hb[7:] + b"\x00garbage")
        assert [m.get_type() for m in _poll(link)] == ["HEARTBEAT"]
        link.send_heartbeat()
        assert pty.read().startswith(b"\xfd")
        pty.replug()  # the cable pulled and plugged back: the old end hangs up
        with pytest.raises(PeerLost, match="went away"):
            for _ in range(20):
                link.poll(0.05)
        port = link.sock
        assert isinstance(port, SerialPort) and port.fd is None
        for _ in range(40):  # reopened by the same name (at most every REOPEN_PERIOD)
            if port.revive():
                break
            select.select([], [], [], 0.02)
        assert port.reopened == 1
        os.write(pty.master, _heartbeat(1))
        assert [m.get_type() for m in _poll(link)] == ["HEARTBEAT"]
    finally:
        link.close()


def test_the_agents_framed_port_takes_frames_through_garbage(pty: Pty) -> None:
    port = FramedSerialPort(parse_serial(str(pty.link)))
    port.open()
    try:
        half = encode_frame(b"cut short", CLIENT_ADDRESS, AGENT_ADDRESS)[:8]
        os.write(pty.master, b"noise\x7d\x7e" + half + encode_frame(b"\x81\x00\x00\x00ping", 1, 0) + b"xx")
        select.select([port], [], [], 1.0)
        data, addr = port.recvfrom(65535)
        assert data == b"\x81\x00\x00\x00ping" and addr == ("serial", CLIENT_ADDRESS)
        with pytest.raises(BlockingIOError):
            port.recvfrom(65535)
        assert port.decoder.truncated >= 1
        port.sendto(b"reply", addr)
        frames = FrameDecoder(CLIENT_ADDRESS).feed(pty.read())
        assert [(f.source, f.payload) for f in frames] == [(AGENT_ADDRESS, b"reply")]
    finally:
        port.close()


@dataclass
class _Settings:
    """What make_link reads (as BridgeOptions has it)."""

    connect: str
    output: str = "rates"
    rate: float = 250.0
    target_system: int = 1
    target_component: int = 0
    max_rate: float = 30.0
    lockstep: bool = False
    max_age: float = 0.05
    max_position_age: float = 0.1
    max_position: float = 1e3
    max_speed: float = 50.0
    max_body_rate: float = 50.0
    zenoh_domain: int = 0
    embed_router: bool = False
    signing_key: bytes | None = None
    zenoh_config: str | None = None
    px4_version: str | None = None
    thrust_hint: bool = True
    telemetry_rate: float | None = None

    @property
    def control_rate(self) -> float:
        return self.rate


def test_a_rate_that_does_not_fit_is_refused_naming_one_that_does() -> None:
    geometry = load_config(ROOT / "configs" / "sih_quadx.toml").geometry
    with pytest.raises(BadAddress) as info:
        make_link(_Settings("serial:/dev/ttyUSB0:57600"), geometry)
    text = str(info.value)
    fitting = mavlink_budget(57600, "rates", 250.0).fitting_rate()
    assert "57600 baud cannot carry 250 Hz" in text and f"at most {int(fitting)} Hz fits" in text
    assert mavlink_budget(57600, "rates", int(fitting)).fits and not mavlink_budget(57600, "rates", fitting + 2).fits
    link = make_link(_Settings("serial:/dev/ttyUSB0:921600"), geometry)
    assert link.connect_note.startswith("; 921600 baud: ") and "used at 250 Hz" in link.connect_note
    assert ", of which PX4's own onboard streams 4 %" in link.connect_note


def test_mavlink_budget_counts_px4s_own_streams_and_the_position_cap() -> None:
    """PX4's onboard mode sends about 3.7 kB/s tiltlink does not ask for, and LOCAL_POSITION_NED is asked for at
    most 100 Hz: both change what fits on a slow line."""
    inbound = [f for f in mavlink_budget(921600, "rates", 250.0).flows if f.inbound]
    by_name = {f.name: f for f in inbound if not f.own}
    assert by_name["LOCAL_POSITION_NED"].bytes_per_second == 40 * 100.0  # 28-byte payload + 12, capped at 100 Hz
    assert by_name["ATTITUDE_QUATERNION"].bytes_per_second == 60 * 250.0
    own = mavlink_budget(921600, "rates", 250.0).own_bytes
    assert 3000.0 < own < 4500.0 and own == sum(f.bytes_per_second for f in inbound if f.own)
    assert {f.name for f in inbound if f.own} >= {"SYS_STATUS", "EXTENDED_SYS_STATE", "SERVO_OUTPUT_RAW", "TIMESYNC"}
    assert len(PX4_ONBOARD_STREAMS) == sum(f.own for f in inbound)
    # 115200 baud: position capped -> 60 B per Hz in; the old count (no own streams, 100 B per Hz) said 103 Hz
    fitting = mavlink_budget(115200, "rates", 250.0).fitting_rate()
    assert 60.0 < fitting < 70.0 and mavlink_budget(115200, "rates", fitting - 0.5).fits
    assert not mavlink_budget(115200, "rates", fitting + 0.5).fits
    # above the cap only the attitude grows: 1 kHz needs 60 kB/s of attitude, not 100 kB/s
    assert mavlink_budget(921600, "rates", 1000.0).fits
    assert mavlink_budget(921600, "motors", 250.0).own_bytes == 0.0  # a simulator sends no onboard streams


def test_xrce_budget_counts_px4s_fixed_publications() -> None:
    topics = ("/fmu/in/vehicle_thrust_setpoint", "/fmu/in/actuator_motors")
    fast = xrce_budget(921600, topics, 250.0, 50.0)
    assert fast.fits and 0.4 < fast.load(True) < 0.6  # PX4's 41 kB/s of publications, framed, of 92 kB/s
    slow = xrce_budget(460800, topics, 250.0, 50.0)
    assert not slow.fits and slow.fitting_rate() == 0.0 and slow.load(True) > MAX_LOAD  # no rate helps
    assert "no rate fits" in slow.refusal()
