"""``OffboardStallWatch``: PX4 reports that our set points stopped reaching it while we are still sending them.

A set-point path can stall without an error on our side: every put returns, PX4 still sends telemetry, but no
set point arrives (seen over Zenoh: the router stopped forwarding to PX4's client for good). What PX4 shows then
is its offboard-loss failsafe: ``vehicle_status`` leaves OFFBOARD (nav_state) or disarms, with ``failsafe`` set,
about COM_OF_LOSS_T after the last set point it received. When that happens while PX4 had said OFFBOARD during
our present stream (no pause in it longer than ``quiet``) and our last set point went out less than ``quiet``
seconds before, the path is stalled: the flight ends as for a lost peer. Leaving OFFBOARD without a failsafe (a
pilot's or a ground station's mode switch) is not a stall, and neither is a failsafe after we stopped sending
(then it is the expected one).

Only ``vehicle_status`` is read: ``vehicle_control_mode`` says the same (``flag_control_offboard_enabled``) and
``failsafe_flags.offboard_control_signal_lost`` would say why, but neither is among the topics the links decode.
"""

from __future__ import annotations

__all__ = ["OffboardStallWatch"]


class OffboardStallWatch:
    """Fed the times set points went out (``published``) and each vehicle state report (``status``)."""

    def __init__(self, quiet: float = 0.5) -> None:
        self.quiet = float(quiet)  # [s] our last set point younger than this: we are still sending
        self.flying_offboard = False  # PX4 said armed in OFFBOARD during our present, unbroken stream
        self.last_put: float | None = None

    def published(self, now: float) -> None:
        """A set point went out at ``now`` [s]. After a pause longer than ``quiet`` the stream starts over: only an
        OFFBOARD that PX4 reports during this stream counts (a failsafe left over from the pause is no stall)."""
        if self.last_put is None or now - self.last_put > self.quiet:
            self.flying_offboard = False
        self.last_put = now

    def status(self, now: float, armed: bool, offboard: bool, failsafe: bool, mode: str = "") -> str | None:
        """One vehicle state report at ``now``: the one-line reason when it shows a stalled path, else None.
        Said once; armed in OFFBOARD again re-arms it."""
        if armed and offboard:
            self.flying_offboard = True
            return None
        if not (self.flying_offboard and failsafe and self.last_put is not None):
            return None
        age = now - self.last_put
        if age > self.quiet:
            return None  # we had stopped sending: PX4's failsafe is the expected answer
        self.flying_offboard = False
        what = f" ({mode})" if mode else ""
        return (
            f"PX4 went into its offboard-loss failsafe{what} while our set points kept going out (the last "
            f"{age * 1e3:.0f} ms ago): they no longer reach it, the path to PX4 stalled"
        )
