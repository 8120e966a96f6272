"""PX4's offboard handshake over Zenoh: ``vehicle_command`` 176 (OFFBOARD) and 400 (arm / disarm), each retried
until ``vehicle_command_ack`` answers, then confirmed in ``vehicle_status``. While it waits, the bridge's
``tick(timeout)`` keeps the set-point stream (and with it ``offboard_control_mode``) alive."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from tiltlink.link.errors import CommandTimeout, OffboardError
from tiltlink.link.vehicle import Tick
from tiltlink.wire.uorb import values as msg

if TYPE_CHECKING:
    from tiltlink.link.zenoh.vehicle import ZenohLink


class Handshake:
    """The handshake steps against ``link``'s vehicle, keeping the stream alive through ``tick``."""

    def __init__(self, link: ZenohLink, tick: Tick) -> None:
        self.link = link
        self.tick = tick

    def command(self, command: int, params: Sequence[float], timeout: float = 1.0, retries: int = 3) -> int:
        """Send ``vehicle_command`` and return ``vehicle_command_ack.result`` (MAV_RESULT numbering)."""
        acks = self.link.telemetry.acks
        for _ in range(retries):
            acks.pop(command, None)
            self.link.send_command(command, params)
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                self.tick(0.002)
                result = acks.pop(command, None)
                if result is not None and result != 5:  # 5: IN_PROGRESS
                    return result
        raise CommandTimeout(
            f"vehicle_command {command} got no vehicle_command_ack from system {self.link.target_system} on "
            f"{self.link.url} after {retries} tries of {timeout:g} s"
        )

    def _run_until(self, done: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() >= deadline:
                return done()
            self.tick(0.001)
        return True

    def _checked(self, what: str, command: int, params: Sequence[float]) -> None:
        try:
            result = self.command(command, params)
        except CommandTimeout as exc:
            raise OffboardError("TIMEOUT", f"{what}: {exc}. Is the target system id right?") from None
        if result != 0:
            raise OffboardError(
                "COMMAND_DENIED",
                f"PX4 refused {what} ({msg.RESULT_NAMES.get(result, result)}; now {self.link.mode}"
                f"{', pre-flight checks failing' if not self.link.telemetry.status.pre_flight_checks_pass else ''}).",
            )

    def start_offboard(self, timeout: float = 3.0) -> None:
        self._checked("OFFBOARD", msg.CMD_DO_SET_MODE, (1.0, 6.0))
        if not self._run_until(lambda: self.link.offboard, timeout):
            raise OffboardError(
                "MODE_NOT_ENTERED",
                f"OFFBOARD was accepted but vehicle_status still shows {self.link.mode} after {timeout:g} s",
            )

    def arm(self, timeout: float = 3.0) -> None:
        if not self.link.telemetry.status.pre_flight_checks_pass:
            self._run_until(lambda: self.link.telemetry.status.pre_flight_checks_pass, timeout)
        self._checked("to arm", msg.CMD_COMPONENT_ARM_DISARM, (1.0,))
        if not self._run_until(lambda: self.link.armed, timeout):
            raise OffboardError(
                "NOT_ARMED", f"arming was accepted but vehicle_status shows disarmed after {timeout:g} s"
            )

    def disarm(self, timeout: float = 3.0, landed_timeout: float = 5.0) -> None:
        """Wait for the land detector, then disarm, retried while PX4 answers TEMPORARILY_REJECTED."""
        self._run_until(lambda: self.link.telemetry.landed is True, landed_timeout)
        deadline = time.monotonic() + landed_timeout
        while True:
            try:
                result = self.command(msg.CMD_COMPONENT_ARM_DISARM, (0.0,))
            except CommandTimeout as exc:
                raise OffboardError("TIMEOUT", f"disarm: {exc}") from None
            if result != 1 or time.monotonic() >= deadline:
                break
            self._run_until(lambda: False, 0.3)
        if result != 0:
            raise OffboardError(
                "COMMAND_DENIED",
                f"PX4 refused to disarm ({msg.RESULT_NAMES.get(result, result)}): its land detector does not see "
                "the vehicle on the ground. It will auto-disarm after landing detection (COM_DISARM_LAND).",
            )
        if not self._run_until(lambda: not self.link.armed, timeout):
            raise OffboardError(
                "STILL_ARMED", f"disarm was accepted but vehicle_status shows armed after {timeout:g} s"
            )


__all__ = ["Handshake"]
