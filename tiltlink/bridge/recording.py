"""What the bridge writes to its flight log, kept off the set point's way: frames are queued while a cycle runs
and written after the set point is out; each control cycle is recorded with its measured period.

Log time (the MCAP log_time of every message, ``log_ns``): in a real-time flight the Unix wall clock [ns], so
Foxglove shows the real date and the log lines up with PX4's own ULog; in lockstep the flight clock (the peer's
simulated time: there is no wall-clock meaning to it). The messages' ``t`` is the flight clock either way (what
``tiltlink replay`` and ``review`` go by). `LOG_TIME` names both for the log's metadata (``log_time``)."""

from __future__ import annotations

import time
from collections.abc import Callable

from tiltlink.control.controller import ControlOutput, VehicleState
from tiltlink.control.reference import Reference
from tiltlink.link.vehicle import Commands, WireItem
from tiltlink.log import CycleRecord, CycleTiming, FlightRecorder, WireRecord

#: the metadata value ``log_time``: what the log times are, by lockstep
LOG_TIME = {False: "unix", True: "flight_clock"}


class FlightLog:
    """The bridge's side of a ``FlightRecorder``. ``clock_ns()``: the flight clock now [ns]; ``log_ns()``: the
    log time now [ns] (module doc)."""

    __slots__ = ("_prev", "clock_ns", "lockstep", "log_ns", "log_time", "period", "queue", "rec")

    def __init__(self, rec: FlightRecorder, clock_ns: Callable[[], int], lockstep: bool, period: float) -> None:
        self.rec = rec
        self.clock_ns = clock_ns
        self.lockstep = lockstep
        self.log_ns: Callable[[], int] = clock_ns if lockstep else time.time_ns
        self.log_time = LOG_TIME[lockstep]
        self.period = period
        self.queue: list[tuple[str, int, int, object]] = []  # (direction, log time, flight clock, frame)
        self._prev: tuple[int | None, float] = (None, 0.0)  # (flight clock [ns], wall send time [s]) of the last cycle

    def frame(self, direction: str, item: object) -> None:
        """Queue a frame (``VehicleLink.on_wire``); written by ``flush`` after the set point is out."""
        t_flight = self.clock_ns()
        self.queue.append((direction, t_flight if self.lockstep else time.time_ns(), t_flight, item))

    def flush(self, item_of: Callable[[object], WireItem]) -> None:
        q = self.queue
        if not q:
            return
        log = self.rec.log_wire
        for direction, t_log, t_flight, item in q:
            log(direction, t_log, WireRecord(*item_of(item)), t_flight)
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
        t_log = t_ns if self.lockstep else time.time_ns()
        self.rec.cycle(CycleRecord(t_log, state, ref, out, phase, cmds, timing, True, t_ns))


__all__ = ["LOG_TIME", "FlightLog"]
