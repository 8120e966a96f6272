"""A small fake PX4 on UDP for the bridge's handshake and safety paths, in a thread: it answers commands like PX4
(COMMAND_ACK, heartbeat mode and armed state) and streams telemetry; a test scripts its faults."""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from tiltlink.wire.mavlink import mavlink, new_parser


@dataclass
class FakePx4:
    """A PX4 stand-in: sys 1 comp 1 on a UDP port; sends to the bridge's port."""

    bridge_port: int
    sysid: int = 1
    rate: float = 200.0  # telemetry [Hz]
    refuse_arm: bool = False
    q: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    telemetry_on: bool = True
    heartbeat_on: bool = True
    intruder: bool = False  # a second system (sysid 42) sends a wildly different attitude
    camera: bool = False  # a camera component (1/100) of the same system sends its own heartbeat
    future_once: bool = False  # the next telemetry sample carries a timestamp an hour ahead
    landed_state: int = 1  # EXTENDED_SYS_STATE: 1 on ground, 2 in air
    received: list[tuple[float, str, Any]] = field(default_factory=list)
    armed: bool = False
    offboard: bool = False

    def __post_init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.001)
        self.enc = new_parser(self.sysid, 1)
        self.intr = new_parser(42, 1)
        self.cam = new_parser(self.sysid, 100)
        self.dec = new_parser()
        self.stop = threading.Event()
        self.t0 = time.monotonic()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _send(self, msg: Any, enc: Any = None) -> None:
        enc = enc or self.enc
        buf = msg.pack(enc)
        enc.seq = (enc.seq + 1) & 0xFF
        self.sock.sendto(buf, ("127.0.0.1", self.bridge_port))

    def _heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if self.armed else 0)
        custom = (6 << 16) if self.offboard else 0x03040000
        self._send(mavlink.MAVLink_heartbeat_message(2, 12, base, custom, 4 if self.armed else 3, 3))
        self._send(mavlink.MAVLink_extended_sys_state_message(0, self.landed_state))
        if self.camera:
            self._send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_CAMERA, 8, 0, 0, 4, 3), self.cam)

    def _telemetry(self, now: float) -> None:
        ms = int((now - self.t0) * 1000)
        if self.future_once:  # one sample stamped an hour ahead
            self.future_once = False
            ms += 3_600_000
        self._send(mavlink.MAVLink_attitude_quaternion_message(ms, *self.q, 0.0, 0.0, 0.0, (0.0,) * 4))
        self._send(mavlink.MAVLink_local_position_ned_message(ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        if self.intruder:
            self._send(
                mavlink.MAVLink_attitude_quaternion_message(ms, 0.0, 1.0, 0.0, 0.0, 5.0, 5.0, 5.0, (0.0,) * 4),
                self.intr,
            )

    def _command(self, m: Any) -> None:
        result = 0
        if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if m.param1 == 1.0:
                if self.refuse_arm:
                    result = 1
                    self._send(
                        mavlink.MAVLink_statustext_message(
                            4, b"Arming denied: Resolve system health failures first", 0, 0
                        )
                    )
                else:
                    self.armed = True
            else:
                self.armed = False
        elif m.command == mavlink.MAV_CMD_DO_SET_MODE:
            self.offboard = int(m.param2) == 6
        self._send(mavlink.MAVLink_command_ack_message(m.command, result))
        self._heartbeat()

    def _run(self) -> None:
        next_hb = next_tel = 0.0
        while not self.stop.is_set():
            now = time.monotonic()
            if self.heartbeat_on and now >= next_hb:
                self._heartbeat()
                next_hb = now + 0.2
            if self.telemetry_on and now >= next_tel:
                self._telemetry(now)
                next_tel = now + 1.0 / self.rate
            try:
                data = self.sock.recv(4096)
            except (TimeoutError, BlockingIOError, ConnectionRefusedError):
                continue
            for m in self.dec.parse_buffer(data) or []:
                self.received.append((time.monotonic(), m.get_type(), m))
                if m.get_type() == "COMMAND_LONG":
                    self._command(m)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(1.0)
        self.sock.close()

    def names(self) -> list[str]:
        return [n for _, n, _ in self.received]

    def setpoints(self) -> list[tuple[float, Any]]:
        return [(t, m) for t, n, m in self.received if n == "SET_ATTITUDE_TARGET"]
