"""PX4's offboard handshake over MAVLink: the ``CommandChannel`` of ``tiltlink.px4.handshake``.

Commands go as COMMAND_LONG (``confirmation`` counts the tries), answers come as COMMAND_ACK; the vehicle's
report is its HEARTBEAT (``custom_mode``: PX4's main mode in bits 16-23, sub mode in 24-31; ``base_mode`` bit 128:
armed), EXTENDED_SYS_STATE's ``landed_state`` and its newest STATUSTEXT (PX4 says there why it refused).
MAVLink does not report pre-flight checks here: ``ready`` is None and arming asks at once.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from tiltlink.link.mavlink.inbox import Connection
from tiltlink.px4.handshake import PX4_MAIN_MODE_OFFBOARD, CommandAck, VehicleReport, take_acks
from tiltlink.wire.mavlink import mavlink, px4_main_mode

ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128
PX4_MAIN_MODE_AUTO, PX4_SUB_MODE_AUTO_LAND = 4, 6


def is_armed(heartbeat: Any) -> bool:
    return heartbeat is not None and bool(heartbeat.base_mode & ARMED_FLAG)


def is_offboard(heartbeat: Any) -> bool:
    return heartbeat is not None and px4_main_mode(heartbeat.custom_mode) == PX4_MAIN_MODE_OFFBOARD


def is_landing(heartbeat: Any) -> bool:
    """PX4's AUTO.LAND (main mode 4, sub mode 6)."""
    if heartbeat is None:
        return False
    mode = int(heartbeat.custom_mode)
    return px4_main_mode(mode) == PX4_MAIN_MODE_AUTO and (mode >> 24) & 0xFF == PX4_SUB_MODE_AUTO_LAND


class MavlinkCommandChannel:
    """The command channel to the autopilot on ``conn``; ``setpoints()`` counts the set points the link sent."""

    def __init__(self, conn: Connection, setpoints: Callable[[], int]) -> None:
        self.conn = conn
        self.setpoints = setpoints
        self.peer = f"system {conn.target_system} on {conn.url}"

    def send_command(self, command: int, params: Sequence[float], attempt: int) -> None:
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        conn = self.conn
        conn.send(
            mavlink.MAVLink_command_long_message(
                conn.target_system, conn.target_component or 1, command, min(attempt, 255), *p[:7]
            )
        )

    def receive_acks(self) -> Sequence[CommandAck]:
        return take_acks(self.conn.acks)

    def report(self) -> VehicleReport:
        conn = self.conn
        hb = conn.heartbeat
        state = conn.landed_state  # EXTENDED_SYS_STATE: 0 undefined, 1 on ground, 2 in air, 3 takeoff, 4 landing
        texts = conn.statustexts
        return VehicleReport(
            offboard=is_offboard(hb),
            armed=is_armed(hb),
            landing=is_landing(hb),
            landed=None if not state else state == mavlink.MAV_LANDED_STATE_ON_GROUND,
            ready=None,
            setpoints=self.setpoints(),
            report_age=conn.heartbeat_age(),
            mode="no heartbeat" if hb is None else f"custom_mode 0x{hb.custom_mode:08x}",
            said=texts[-1][1] if texts else "",
        )


__all__ = ["MavlinkCommandChannel", "is_armed", "is_landing", "is_offboard"]
