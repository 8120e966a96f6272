"""Runs ``tiltlink.px4.handshake``'s machine against a link's ``CommandChannel`` on the wall clock.

The shell around the pure machine: it reads the clock, the channel's report and acknowledgements, sends what the
machine asks for and, between two steps, calls the bridge's ``tick(timeout)`` instead of sleeping, so the
set-point stream (PX4's proof of life) never pauses while a command waits.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from tiltlink.link.errors import OffboardError
from tiltlink.px4.handshake import (
    ARM,
    DISARM,
    OFFBOARD,
    TIMING,
    CommandChannel,
    Failed,
    Handshake,
    HandshakeTiming,
    SendCommand,
    Step,
)


def run_step(
    channel: CommandChannel,
    step: Step,
    tick: Callable[[float], None],
    timing: HandshakeTiming = TIMING,
    clock: Callable[[], float] = time.monotonic,
) -> bool:
    """Run ``step`` to its end; returns whether an acknowledgement came (False: the report alone showed it done).

    Raises ``OffboardError`` with the machine's result name (TIMEOUT, COMMAND_DENIED, ...) and message.
    """
    machine = Handshake(step, timing, channel.peer)
    channel.receive_acks()  # answers to earlier commands are not this step's
    while True:
        for action in machine.step(clock(), channel.report(), channel.receive_acks()):
            if isinstance(action, SendCommand):
                channel.send_command(action.command, action.params, action.attempt)
            elif isinstance(action, Failed):
                raise OffboardError(action.result, action.message)
            else:
                return action.acknowledged
        tick(timing.poll)


class OffboardStepsOverChannel:
    """The bridge's ``OffboardSteps`` (``tiltlink.link.vehicle``) for a link that has ``command_channel()``: each
    step is the shared machine run through ``run_step``, so every link asks PX4 the same way."""

    def command_channel(self) -> CommandChannel:
        raise NotImplementedError

    def start_offboard(self, tick: Callable[[float], None]) -> None:
        run_step(self.command_channel(), OFFBOARD, tick)

    def arm(self, tick: Callable[[float], None]) -> None:
        run_step(self.command_channel(), ARM, tick)

    def disarm(self, tick: Callable[[float], None]) -> None:
        run_step(self.command_channel(), DISARM, tick)


__all__ = ["OffboardStepsOverChannel", "run_step"]
