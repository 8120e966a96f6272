"""What the bridge writes to its flight log, kept off the set point's way: frames are queued while a cycle runs
and written after the set point is out; each control cycle is recorded with its measured period."""

from __future__ import annotations

import time
from collections.abc import Callable

from tiltlink.control.controller import ControlOutput, VehicleState
from tiltlink.control.reference import Reference
from tiltlink.link.vehicle import Commands, WireItem
from tiltlink.log import CycleTiming, FlightRecorder, WireRecord


class FlightLog:
    """The bridge's side of a ``FlightRecorder``. ``clock_ns()``: the flight clock now [ns]."""

    __slots__ = ("_prev", "clock_ns", "lockstep", "period", "queue", "rec")

    def __init__(self, rec: FlightRecorder, clock_ns: Callable[[], int], lockstep: bool, period: float) -> None:
        self.rec = rec
        self.clock_ns = clock_ns
        self.lockstep = lockstep
        self.period = period
        self.queue: list[tuple[str, int, object]] = []
        self._prev: tuple[int | None, float] = (None, 0.0)  # (flight clock [ns], wall send time [s]) of the last cycle

    def frame(self, direction: str, item: object) -> None:
        """Queue a frame (``VehicleLink.on_wire``); written by ``flush`` after the set point is out."""
        self.queue.append((direction, self.clock_ns(), item))

    def flush(self, item_of: Callable[[object], WireItem]) -> None:
        q = self.queue
        if not q:
            return
        log = self.rec.log_wire
        for direction, t_ns, item in q:
            log(direction, t_ns, WireRecord(*item_of(item)))
        q.clear()

    def cycle(
        self,
        state: VehicleState,
        ref: Reference,
        out: ControlOutput,
        phase: str,
        cmds: Commands,
        late: bool,
        t_send: float,
        compute_s: float,
        arrival: float,
    ) -> None:
        """Record one control cycle: the measured period since the previous one (flight clock in lockstep, wall
        clock in real time), the compute time, and the telemetry's age at the send (``arrival`` [s, monotonic])."""
        t_ns = self.clock_ns()
        prev_ns, prev_send = self._prev
        if prev_ns is None:
            period = self.period
        else:
            period = (t_ns - prev_ns) * 1e-9 if self.lockstep else t_send - prev_send
        self._prev = (t_ns, t_send)
        timing: CycleTiming = {
            "period_s": period,
            "compute_s": compute_s,
            "telemetry_age_s": max(0.0, time.monotonic() - arrival),
            "late": bool(late),
        }
        self.rec.cycle(t_ns, state, ref, out, phase, cmds, timing)


__all__ = ["FlightLog"]
