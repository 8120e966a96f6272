"""PX4's offboard handshake over MAVLink: OFFBOARD -> arm, and disarm at the end.

Each step returns or raises an ``OffboardError`` whose ``result`` names it, MAVSDK style, with the reason and the
remedy in the message. While a step waits, the caller's ``tick(timeout)`` keeps the set-point stream alive: it
polls the link, updates telemetry and sends set points when due, so PX4 sees proof of life all the time (it
refuses to arm into OFFBOARD without it and leaves OFFBOARD after COM_OF_LOSS_T without it).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from tiltlink.link.errors import CommandTimeout, OffboardError
from tiltlink.link.mavlink.framing import PX4_CUSTOM_MODE_OFFBOARD, PX4_MAIN_MODE_OFFBOARD, mavlink, px4_main_mode
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.link.mavlink.transport import result_name

MAV_CMD_DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE  # 176
MAV_CMD_COMPONENT_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM  # 400
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128
COMMAND_TIMEOUT = 0.5  # [s] wait for one try's COMMAND_ACK (loopback and radio round trips are far shorter)
COMMAND_TRIES = 8
CONFIRM_TIMEOUT = 5.0
"""[s] for the 1 Hz HEARTBEAT to show an accepted mode, arm or disarm: five heartbeats, so a lossy link (40 % of
telemetry lost: all of 3 heartbeats in 6 % of waits, of 5 in 1 %) does not turn a done command into an error."""


def is_armed(heartbeat: Any) -> bool:
    return heartbeat is not None and bool(heartbeat.base_mode & ARMED_FLAG)


def is_offboard(heartbeat: Any) -> bool:
    return heartbeat is not None and px4_main_mode(heartbeat.custom_mode) == PX4_MAIN_MODE_OFFBOARD


class Offboard:
    """The handshake against one PX4 (or the SITL autopilot) on ``conn``, streaming through ``tick``."""

    def __init__(self, conn: Connection, tick: Callable[[float], None]) -> None:
        self.conn = conn
        self.tick = tick

    def run_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Keep ticking until ``done()`` or ``timeout`` [s] of wall clock; returns done()."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() >= deadline:
                return done()
            self.tick(0.001)
        return True

    def _said(self) -> str:
        """The autopilot's latest STATUSTEXT, as a suffix for error messages ("" if none)."""
        texts = self.conn.statustexts
        return f' The autopilot said: "{texts[-1][1]}".' if texts else ""

    def _command(self, what: str, command: int, params: tuple[float, ...]) -> int:
        """One handshake command, tried ``COMMAND_TRIES`` times ``COMMAND_TIMEOUT`` [s] apart (4 s in all).

        Each try is lost when the command or its COMMAND_ACK is: at a loss ``L`` each way all tries fail with
        ``(1 - (1 - L)**2) ** COMMAND_TRIES``. With 3 tries of 1 s that was 13 % per command at 30 % loss, and a flight
        has three (OFFBOARD, arm, disarm): about a third of such flights ended in exit 5 (bench.faults). With 8
        tries of 0.5 s: 0.5 % per command at 30 %, 0.03 % at 20 %. Every command here is idempotent (a repeated
        OFFBOARD or arm is answered ACCEPTED)."""
        try:
            return self.conn.command_long(
                command, params, timeout=COMMAND_TIMEOUT, retries=COMMAND_TRIES, tick=self.tick
            )
        except CommandTimeout as exc:
            if self.conn.heartbeat_age() < 2.0:
                hint = "Its heartbeats do arrive: a link losing many frames, or an autopilot ignoring the command?"
            else:
                hint = "Is the target system id right?"
            raise OffboardError("TIMEOUT", f"{what}: {exc}. {hint}") from None

    def start_offboard(self, timeout: float = CONFIRM_TIMEOUT) -> None:
        """DO_SET_MODE OFFBOARD (1, 6, 0), then wait for the heartbeat to show it."""
        base = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        result = self._command("OFFBOARD", MAV_CMD_DO_SET_MODE, (base, float(PX4_MAIN_MODE_OFFBOARD), 0.0))
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise OffboardError(
                "COMMAND_DENIED",
                f"the autopilot refused OFFBOARD ({result_name(result)}). PX4 needs a live "
                f"setpoint stream and a local position estimate.{self._said()}",
            )
        if not self.run_until(lambda: is_offboard(self.conn.heartbeat), timeout):
            mode = self.conn.heartbeat.custom_mode if self.conn.heartbeat is not None else None
            raise OffboardError(
                "MODE_NOT_ENTERED",
                f"OFFBOARD was accepted but the heartbeat still shows custom_mode {mode!r} after {timeout:g} s "
                f"(expected 0x{PX4_CUSTOM_MODE_OFFBOARD:08x}).",
            )

    def arm(self, timeout: float = CONFIRM_TIMEOUT) -> None:
        """COMPONENT_ARM_DISARM(1), then wait for the heartbeat's armed flag."""
        result = self._command("arm", MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise OffboardError(
                "COMMAND_DENIED",
                f"the autopilot refused to arm ({result_name(result)}). Pre-flight checks failing "
                f"or no setpoint stream.{self._said()}",
            )
        if not self.run_until(lambda: is_armed(self.conn.heartbeat), timeout):
            raise OffboardError(
                "NOT_ARMED", f"arming was accepted but the heartbeat shows disarmed after {timeout:g} s"
            )

    def disarm(self, timeout: float = CONFIRM_TIMEOUT, landed_timeout: float = 5.0) -> None:
        """Wait for the land detector (EXTENDED_SYS_STATE on ground), COMPONENT_ARM_DISARM(0), retried while
        the autopilot answers TEMPORARILY_REJECTED, then wait for the heartbeat to show disarmed."""
        self.run_until(lambda: self.conn.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND, landed_timeout)
        deadline = time.monotonic() + landed_timeout
        while True:
            result = self._command("disarm", MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))
            if result == mavlink.MAV_RESULT_ACCEPTED or result != mavlink.MAV_RESULT_TEMPORARILY_REJECTED:
                break
            if time.monotonic() >= deadline:
                break
            self.run_until(lambda: False, 0.3)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise OffboardError(
                "COMMAND_DENIED",
                f"the autopilot refused to disarm ({result_name(result)}): its land detector does "
                "not see the vehicle on the ground. It will auto-disarm after landing detection (COM_DISARM_LAND)."
                f"{self._said()}",
            )
        if not self.run_until(lambda: not is_armed(self.conn.heartbeat), timeout):
            raise OffboardError("STILL_ARMED", f"disarm was accepted but the heartbeat shows armed after {timeout:g} s")


__all__ = ["Offboard", "OffboardError", "is_armed", "is_offboard"]
