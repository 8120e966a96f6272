"""A small PX4 stand-in for the parameter protocol, in a thread on a UDP socket (tests only).

It speaks as system 1 / component 1 to ``peer``: a HEARTBEAT every 0.1 s and ATTITUDE_QUATERNION every 10 ms
(telemetry that must keep flowing while parameters are read), and answers as PX4 does
(docs/px4.md#parameters): PARAM_REQUEST_READ by name -> PARAM_VALUE (integers bytewise) or PARAM_ERROR
error 1 for an unknown name; PARAM_SET -> PARAM_VALUE with the new value. ``silent`` names are never answered;
``wrong_echo`` names are echoed with another value; ``drop_first`` requests of a name are ignored once each.
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

from tiltlink.wire.mavlink import mavlink, new_parser
from tiltlink.wire.mavlink_framing import FrameParser
from tiltlink.wire.params import INT32, REAL32, decode_value, encode_value, f32

SIH_PARAMS: dict[str, tuple[float | int, int]] = {"CA_ROTOR_COUNT": (4, INT32), "NAV_RCL_ACT": (2, INT32)}
for _i, (_px, _py, _km) in enumerate([(1.0, 1.0, 0.05), (-1.0, -1.0, 0.05), (1.0, -1.0, -0.05), (-1.0, 1.0, -0.05)]):
    SIH_PARAMS.update({f"CA_ROTOR{_i}_PX": (_px, REAL32), f"CA_ROTOR{_i}_PY": (_py, REAL32),
                       f"CA_ROTOR{_i}_KM": (_km, REAL32), f"CA_ROTOR{_i}_CT": (6.5, REAL32)})  # fmt: skip
for _a, (_p, _ii, _d) in zip(("ROLL", "PITCH", "YAW"), [(0.15, 0.2, 0.003), (0.15, 0.2, 0.003), (0.2, 0.1, 0.0)]):
    SIH_PARAMS.update({f"MC_{_a}RATE_P": (_p, REAL32), f"MC_{_a}RATE_I": (_ii, REAL32),
                       f"MC_{_a}RATE_D": (_d, REAL32), f"MC_{_a}RATE_K": (1.0, REAL32),
                       f"MC_{_a}RATE_FF": (0.0, REAL32)})  # fmt: skip
SIH_PARAMS.update({"MC_YAW_TQ_CUTOFF": (2.0, REAL32), "MPC_THR_HOVER": (0.5, REAL32), "THR_MDL_FAC": (0.0, REAL32),
                   "COM_OF_LOSS_T": (1.0, REAL32)})  # fmt: skip


class FakePx4:
    def __init__(self, peer_port: int, params: dict[str, tuple[float | int, int]] | None = None) -> None:
        self.params = {k: (decode_value(encode_value(v, t), t), t) for k, (v, t) in (params or SIH_PARAMS).items()}
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.005)
        self.peer = ("127.0.0.1", peer_port)
        self.mav = new_parser(1, 1)
        self.frames = FrameParser()
        self.silent: set[str] = set()
        self.wrong_echo: set[str] = set()
        self.drop_first: set[str] = set()
        self.requests: list[tuple[str, str]] = []  # (READ/SET, name)
        self.sets: list[tuple[str, float | int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> FakePx4:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _send(self, msg: Any) -> None:
        try:
            self.sock.sendto(msg.pack(self.mav), self.peer)
        except OSError:
            pass
        self.mav.seq = (self.mav.seq + 1) & 0xFF

    def _value(self, name: str) -> None:
        names = sorted(self.params)
        value, ptype = self.params[name]
        self._send(mavlink.MAVLink_param_value_message(name.encode(), encode_value(value, ptype), ptype, len(names),
                                                       names.index(name)))  # fmt: skip

    def _handle(self, m: Any) -> None:
        t = m.get_type()
        if t not in ("PARAM_REQUEST_READ", "PARAM_SET"):
            return
        name = str(m.param_id)
        self.requests.append(("READ" if t == "PARAM_REQUEST_READ" else "SET", name))
        if name in self.silent:
            return
        if name in self.drop_first:
            self.drop_first.discard(name)
            return
        if name not in self.params:
            self._send(mavlink.MAVLink_param_error_message(255, 190, name.encode(), -1, 1))
            return
        if t == "PARAM_SET":
            ptype = self.params[name][1]
            value = decode_value(float(m.param_value), ptype)
            if name in self.wrong_echo:
                value = value + 1 if ptype == INT32 else f32(float(value) + 0.5)
            self.params[name] = (value, ptype)
            self.sets.append((name, value))
        self._value(name)

    def _run(self) -> None:
        next_hb = next_att = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 0.1
                self._send(mavlink.MAVLink_heartbeat_message(2, 12, 29, 0x03040000, 3, 3))
            if now >= next_att:
                next_att = now + 0.01
                self._send(mavlink.MAVLink_attitude_quaternion_message(int(now * 1e3) & 0xFFFFFFFF, 1, 0, 0, 0,
                                                                       0, 0, 0, (0, 0, 0, 0)))  # fmt: skip
            try:
                data, _ = self.sock.recvfrom(65535)
            except (TimeoutError, BlockingIOError):
                continue
            except OSError:
                return
            for frame, msg_id, _s, _c in self.frames.feed(data, keep_tail=False):
                self._handle(self.frames.decode(frame, msg_id))


__all__ = ["SIH_PARAMS", "FakePx4"]
