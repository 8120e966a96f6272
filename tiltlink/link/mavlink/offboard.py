"""The PX4 offboard handshake: stream setpoints -> OFFBOARD -> arm, and disarm at the end.

Each step returns or raises a named result, MAVSDK style, with the reason and the remedy in the message. The
setpoint stream is kept alive by the caller's ``pump(messages)``: it is called on every poll with the messages
received meanwhile, updates telemetry and sends setpoints when they are due, so PX4 sees proof of life all the
time (it refuses to arm into OFFBOARD without it and leaves OFFBOARD after COM_OF_LOSS_T without it).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from tiltlink.link.mavlink.framing import PX4_CUSTOM_MODE_OFFBOARD, PX4_MAIN_MODE_OFFBOARD, mavlink, px4_main_mode
from tiltlink.link.mavlink.transport import RESULT_NAMES, CommandTimeout, Link

MAV_CMD_DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE  # 176
MAV_CMD_COMPONENT_ARM_DISARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM  # 400
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # 128


class OffboardError(RuntimeError):
    """A handshake step failed; ``result`` names it (NO_SETPOINT_SET, COMMAND_DENIED, TIMEOUT, ...)."""

    def __init__(self, result: str, message: str) -> None:
        super().__init__(message)
        self.result = result


def is_armed(heartbeat: Any) -> bool:
    return heartbeat is not None and bool(heartbeat.base_mode & ARMED_FLAG)


def is_offboard(heartbeat: Any) -> bool:
    return heartbeat is not None and px4_main_mode(heartbeat.custom_mode) == PX4_MAIN_MODE_OFFBOARD


class Offboard:
    """The handshake against one PX4 (or the SITL autopilot) on ``link``, streaming through ``pump``.

    ``pump(messages)`` must be called with every batch of received messages and send due setpoints;
    ``streamed()`` returns how many setpoints have been sent so far; ``say(text)`` reports progress.
    """

    def __init__(
        self,
        link: Link,
        pump: Callable[[list[Any]], None],
        streamed: Callable[[], int],
        say: Callable[[str], None] = lambda s: None,
    ) -> None:
        self.link = link
        self.pump = pump
        self.streamed = streamed
        self.say = say

    def run_until(self, done: Callable[[], bool], timeout: float) -> bool:
        """Keep pumping until ``done()`` or ``timeout`` [s] of wall clock; returns done()."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() >= deadline:
                return done()
            self.pump(self.link.poll(0.001))
        return True

    def prestream(self, count: int, timeout: float = 10.0) -> None:
        """Stream at least ``count`` setpoints before asking for OFFBOARD (PX4 wants > 2 Hz beforehand)."""
        start = self.streamed()
        if not self.run_until(lambda: self.streamed() - start >= count, timeout):
            raise OffboardError(
                "NO_SETPOINT_SET",
                f"could not stream {count} setpoints within {timeout:g} s (sent {self.streamed() - start}): "
                "no valid telemetry to compute them from? Check the telemetry rates reported above.",
            )

    def _said(self) -> str:
        """The autopilot's latest STATUSTEXT, as a suffix for error messages ("" if none)."""
        texts = self.link.statustexts
        return f' The autopilot said: "{texts[-1][1]}".' if texts else ""

    def _command(self, what: str, command: int, params: tuple[float, ...]) -> int:
        try:
            return self.link.command_long(command, params, timeout=1.0, retries=3, tick=self.pump)
        except CommandTimeout as exc:
            raise OffboardError("TIMEOUT", f"{what}: {exc}. Is the target system id right?") from None

    def start_offboard(self, timeout: float = 3.0) -> None:
        """DO_SET_MODE OFFBOARD (1, 6, 0), then wait for the heartbeat to show it."""
        self.say("switching to OFFBOARD")
        base = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
        result = self._command("OFFBOARD", MAV_CMD_DO_SET_MODE, (base, float(PX4_MAIN_MODE_OFFBOARD), 0.0))
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise OffboardError(
                "COMMAND_DENIED",
                f"the autopilot refused OFFBOARD ({RESULT_NAMES.get(result, result)}). PX4 needs a live "
                f"setpoint stream and a local position estimate.{self._said()}",
            )
        if not self.run_until(lambda: is_offboard(self.link.heartbeat), timeout):
            mode = self.link.heartbeat.custom_mode if self.link.heartbeat is not None else None
            raise OffboardError(
                "MODE_NOT_ENTERED",
                f"OFFBOARD was accepted but the heartbeat still shows custom_mode {mode!r} after {timeout:g} s "
                f"(expected 0x{PX4_CUSTOM_MODE_OFFBOARD:08x}).",
            )

    def arm(self, timeout: float = 3.0) -> None:
        """COMPONENT_ARM_DISARM(1), then wait for the heartbeat's armed flag."""
        self.say("arming")
        result = self._command("arm", MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise OffboardError(
                "COMMAND_DENIED",
                f"the autopilot refused to arm ({RESULT_NAMES.get(result, result)}). Pre-flight checks failing "
                f"or no setpoint stream.{self._said()}",
            )
        if not self.run_until(lambda: is_armed(self.link.heartbeat), timeout):
            raise OffboardError(
                "NOT_ARMED", f"arming was accepted but the heartbeat shows disarmed after {timeout:g} s"
            )

    def disarm(self, timeout: float = 3.0, landed_timeout: float = 5.0) -> None:
        """Wait for the land detector (EXTENDED_SYS_STATE on ground), COMPONENT_ARM_DISARM(0), retried while
        the autopilot answers TEMPORARILY_REJECTED, then wait for the heartbeat to show disarmed."""
        self.say("disarming")
        self.run_until(lambda: self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND, landed_timeout)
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
                f"the autopilot refused to disarm ({RESULT_NAMES.get(result, result)}): its land detector does "
                "not see the vehicle on the ground. It will auto-disarm after landing detection (COM_DISARM_LAND)."
                f"{self._said()}",
            )
        if not self.run_until(lambda: not is_armed(self.link.heartbeat), timeout):
            raise OffboardError("STILL_ARMED", f"disarm was accepted but the heartbeat shows armed after {timeout:g} s")

    @property
    def landed_state(self) -> int | None:
        """EXTENDED_SYS_STATE.landed_state of the last one received (None if none yet)."""
        return self.link.landed_state


__all__ = ["Offboard", "OffboardError", "is_armed", "is_offboard"]
