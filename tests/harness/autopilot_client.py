"""The SITL's autopilot core in process, with a client that sends it decoded MAVLink messages and reads back what
it answers: flight modes driven without sockets."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from sitl.autopilot import AutopilotCore, load_vehicle_with_autopilot
from sitl.autopilot.common import quat_ned, vec_ned
from sitl.px4.control import yaw_of
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

SIH = ROOT / "configs" / "sih_quadx.toml"


NAN = math.nan


# MAVSDK's type masks (offboard_impl.cpp): position + yaw, velocity + yaw
MASK_POSITION = 0x09F8


MASK_VELOCITY = 0x09C7


class Capture:
    """The autopilot's output, decoded."""

    def __init__(self) -> None:
        self.parser = mavlink.MAVLink(None)
        self.msgs: list[Any] = []

    def write(self, buf: bytes) -> None:
        self.msgs.extend(self.parser.parse_buffer(buf) or [])

    def of(self, mtype: str) -> list[Any]:
        return [m for m in self.msgs if m.get_type() == mtype]


class CoreClient:
    """An AutopilotCore and a client that sends decoded messages to it (the vehicle under test)."""

    def __init__(self, config: Path = SIH) -> None:
        params, ap = load_vehicle_with_autopilot(config)
        self.out = Capture()
        self.core = AutopilotCore(params, mavlink.MAVLink(self.out, 1, 1), "px4-1.14", ap)
        self.enc, self.dec = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None)

    def send(self, msg: Any) -> bool:
        return self.core.handle(self.dec.parse_buffer(msg.pack(self.enc))[0])

    def command(self, cmd: int, *p: float) -> int:
        """COMMAND_LONG with params p (NaN-padded to 7); returns the ACK's result."""
        params = [*p, *[NAN] * (7 - len(p))]
        self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *params))
        acks = [a for a in self.out.of("COMMAND_ACK") if a.command == cmd]
        return int(acks[-1].result)

    def position_target(self, x: float, y: float, z: float, yaw: float, mask: int = MASK_POSITION) -> bool:
        return self.send(
            mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, mask, x, y, z, 0, 0, 0, 0, 0, 0, yaw, 0)
        )

    def velocity_target(self, vx: float, vy: float, vz: float, yaw: float) -> bool:
        return self.send(
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 1, MASK_VELOCITY, 0, 0, 0, vx, vy, vz, 0, 0, 0, yaw, 0
            )
        )

    def fly(self, seconds: float, each: Any = None, every: float = 0.05) -> None:
        for _ in range(round(seconds / every)):
            if each is not None:
                each()
            self.core.advance(every)

    @property
    def p(self) -> np.ndarray:
        return vec_ned(self.core.vehicle.state.p)

    @property
    def v(self) -> np.ndarray:
        return vec_ned(self.core.vehicle.state.v)

    @property
    def yaw(self) -> float:
        return yaw_of(quat_ned(self.core.vehicle.state.q))

    def texts(self) -> list[str]:
        return [
            bytes(m.text.encode() if isinstance(m.text, str) else m.text).decode() for m in self.out.of("STATUSTEXT")
        ]
