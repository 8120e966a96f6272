"""The safety gate between the controller and the link: what to send when the input cannot be trusted.

Pure: no clock of its own (the caller passes ``clock``: the peer's flight clock in lockstep, the monotonic wall
clock in real time), no I/O. Rules:

- a good cycle (no ``problem``, finite ``commands``) sends its commands, which become the last safe command;
- a bad cycle (stale telemetry, a group whose newest sample was rejected as non-finite, implausible, non-unit or
  time-jumped, or a non-finite controller output: ``problem`` says which) sends no new control: the hold is sent,
  for at most ``grace`` seconds of ``clock`` since the first bad cycle of the run of bad cycles. The hold is
  ``hold(last safe command, attitude of the last good cycle)``, made once per run of bad cycles: by default the
  last safe command itself; in ``rates`` output the bridge passes ``SetpointEncoder.hold``, a level attitude at
  the last heading near hover thrust, because a held body-rate set point keeps the autopilot's rate loop turning
  the vehicle (it is also the set point the autopilot keeps after streaming stops);
- after that (or if the elapsed time is not finite) ``judge`` returns None: stop streaming, so the autopilot's
  own offboard-loss failsafe takes over. The gate stays stopped until ``reset``.

``note`` is set on the cycles worth reporting (the first bad one, the first good one after bad ones), else None.
"""

from __future__ import annotations

import math
from collections.abc import Callable

Commands = tuple[float, ...]
Quat = tuple[float, float, float, float]
HoldOf = Callable[[Commands, Quat], Commands]


def hold_last(last: Commands, q: Quat) -> Commands:
    """The default hold: the last safe command unchanged."""
    return last


class SafetyGate:
    """Send ``hold_of(last safe command, its attitude)`` for ``grace`` [s] on bad input, then stop. ``idle``: the
    command before any good cycle (motors stopped, zero rates and thrust)."""

    __slots__ = ("bad_since", "grace", "held", "hold", "hold_of", "last", "last_q", "note", "reason", "stopped")

    def __init__(self, grace: float, idle: Commands, hold_of: HoldOf = hold_last) -> None:
        self.grace = float(grace)
        self.hold_of = hold_of
        self.last = idle
        self.last_q: Quat | None = None  # the attitude of the last good cycle (None: none yet, hold ``idle``)
        self.hold = idle  # what the current run of bad cycles sends
        self.bad_since: float | None = None  # clock of the first bad cycle of the current run of bad cycles
        self.reason = ""  # the problem of that first bad cycle
        self.held = False  # the last judged cycle held the last safe command
        self.note: str | None = None
        self.stopped = False

    def judge(
        self, clock: float, commands: Commands | None, problem: str | None, q: Quat = (1.0, 0.0, 0.0, 0.0)
    ) -> Commands | None:
        """The commands to send this cycle, or None to stop streaming. ``q``: the attitude the commands were
        computed from (body -> earth, as the hold function takes it)."""
        if self.stopped:
            self.note = None
            return None
        if problem is None and commands is not None:
            self.note = "telemetry valid again; control resumed" if self.bad_since is not None else None
            self.bad_since = None
            self.held = False
            self.last = commands
            self.last_q = q
            return commands
        if self.bad_since is None:
            self.bad_since = clock
            self.reason = problem or "no control output"
            self.hold = self.last if self.last_q is None else self.hold_of(self.last, self.last_q)
            what = "the last safe command" if self.hold is self.last else "a level attitude"
            self.note = f"no new control: {self.reason}; holding {what}"
        else:
            self.note = None
        elapsed = clock - self.bad_since
        if elapsed > self.grace or not math.isfinite(elapsed):
            self.stopped = True
            return None
        self.held = True
        return self.hold

    @property
    def stop_message(self) -> str:
        return (
            f"stopped streaming setpoints: {self.reason} for more than {self.grace:g} s; "
            "the autopilot's own offboard-loss failsafe takes over"
        )

    def reset(self, idle: Commands) -> None:
        """Start over (after a reconnect)."""
        self.__init__(self.grace, idle, self.hold_of)  # type: ignore[misc]


__all__ = ["Commands", "HoldOf", "SafetyGate", "hold_last"]
