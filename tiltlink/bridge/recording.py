"""What the bridge writes to its flight log, kept off the set point's way: the link queues its frames while a cycle
runs (``VehicleLink.record_wire``) and the bridge writes them after the set point is out; each control cycle is
recorded with its measured period.

Log time (the MCAP log_time of every message, ``log_ns``): in a real-time flight the Unix wall clock [ns], so
Foxglove shows the real date and the log lines up with PX4's own ULog; in lockstep the flight clock (the peer's
simulated time: there is no wall-clock meaning to it). The messages' ``t`` is the flight clock either way (what
``tiltlink replay`` and ``review`` go by). `LOG_TIME` names both for the log's metadata (``log_time``)."""

from __future__ import annotations

import time
from collections.abc import Callable

from tiltlink.control.controller import ControlOutput, VehicleState
from tiltlink.control.quat import Vec3
from tiltlink.control.reference import Reference
from tiltlink.link.vehicle import Commands, WireSource
from tiltlink.log import CycleRecord, CycleTiming, FlightRecorder

#: the metadata value ``log_time``: what the log times are, by lockstep
LOG_TIME = {False: "unix", True: "flight_clock"}


class FlightLog:
    """The bridge's side of a ``FlightRecorder``. ``clock_ns()``: the flight clock now [ns]; ``log_ns()``: the
    log time now [ns] (module doc)."""

    __slots__ = ("_prev", "clock_ns", "dropped", "lockstep", "log_ns", "log_time", "period", "rec")

    def __init__(self, rec: FlightRecorder, clock_ns: Callable[[], int], lockstep: bool, period: float) -> None:
        self.rec = rec
        self.clock_ns = clock_ns
        self.lockstep = lockstep
        self.log_ns: Callable[[], int] = clock_ns if lockstep else time.time_ns
        self.log_time = LOG_TIME[lockstep]
        self.period = period
        self.dropped = 0  # the link's unrecorded frames, as last said
        self._prev: tuple[int | None, float] = (None, 0.0)  # (flight clock [ns], wall send time [s]) of the last cycle

    def frames(self, link: WireSource) -> None:
        """Write the frames ``link`` queued since the last call (decoded now, after the set point is out).

        Their times: in real time each frame's own (the link's monotonic stamp, shifted onto the Unix clock for
        the log time and onto the flight clock); in lockstep the flight clock now, as the peer's clock has no
        monotonic counterpart (it advances only with the peer's telemetry, drained after every poll). One
        ``FlightRecorder.log_frames`` call per drain."""
        events = link.drain_records()
        if link.wire_dropped != self.dropped:
            self.dropped = link.wire_dropped
            self.rec.event(self.log_ns(), "WARN", f"{self.dropped} frames not recorded: the link's queue was full")
        if not events:
            return
        t_flight = self.clock_ns()
        if self.lockstep:
            self.rec.log_frames(events, 0, 0, t_flight)
        else:
            t_mono, t_unix = time.monotonic_ns(), time.time_ns()  # a frame's age now: t_mono - its t_ns
            self.rec.log_frames(events, t_unix - t_mono, t_flight - t_mono)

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
        measured: tuple[Vec3, Vec3] | None = None,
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
        self.rec.cycle(CycleRecord(t_log, state, ref, out, phase, cmds, timing, True, t_ns, measured))


__all__ = ["LOG_TIME", "FlightLog"]
