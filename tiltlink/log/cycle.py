"""What one control cycle writes, on which topic: the `CycleRecord` a caller hands a recorder, `cycle_messages`
(its messages, built once: the recorder encodes them, a recorder that keeps messages keeps them) and
`record_cycle`, which writes them to a `TopicSink` (on the 1 kHz control loop: keep it lean)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, TypedDict

if TYPE_CHECKING:
    from tiltlink.control.controller import ControlOutput, Reference, VehicleState
    from tiltlink.control.quat import Vec3


class CycleTiming(TypedDict):
    """Control-loop timing of one cycle (/tiltlink/timing without ``t``)."""

    period_s: float  # time since the previous cycle [s]
    compute_s: float  # time spent computing this cycle [s]
    telemetry_age_s: float  # age of the newest telemetry used [s]
    late: bool  # the cycle missed its deadline


class CycleRecord(NamedTuple):
    """One control cycle as a recorder takes it (``FlightRecorder.cycle``).

    A NamedTuple rather than a frozen dataclass: it is built once per cycle at up to 1 kHz, and on CPython 3.11
    a 9-field frozen dataclass costs 2.6 us to build against 0.6 us for this.
    """

    t_ns: int  # log time [ns] (`tiltlink.log.protocol`)
    state: VehicleState  # the state the controller saw
    ref: Reference  # the reference it tracked
    out: ControlOutput  # what it computed
    phase: str  # the mission phase ("takeoff", "scenario", "land", ...)
    cmds: Sequence[float]  # the commands as sent
    timing: CycleTiming  # the /tiltlink/timing fields other than ``t``
    #: True: the reference carries yaw_rate, override, f and has_f as well (``tiltlink replay`` rebuilds it
    #: exactly); False leaves them out, as a producer that fills only the contract's fields would
    exact_reference: bool = True
    t_flight_ns: int | None = None  # the flight clock [ns] that the messages' ``t`` holds; None: ``t_ns``
    #: (p, v) as the telemetry sampled them when ``state`` holds them brought forward to the attitude's time
    #: (``tiltlink.control.prediction``), recorded as ``p_meas``/``v_meas``; None: ``state``'s are the samples
    measured: tuple[Vec3, Vec3] | None = None


class TopicSink(Protocol):
    """What `record_cycle` writes to: `tiltlink.log.recorder.Recorder`, or a recorder that keeps messages."""

    def log(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None: ...

    def pose(
        self,
        t_ns: int,
        p: Sequence[float],
        q: Sequence[float],
        q_d: Sequence[float],
        p_ref: Sequence[float] | None = None,
    ) -> None: ...


#: the topics of `cycle_messages`, in its order
CYCLE_TOPICS = ("/tiltlink/state", "/tiltlink/reference", "/tiltlink/errors", "/tiltlink/control", "/tiltlink/timing")


def cycle_messages(cycle: CycleRecord) -> tuple[dict[str, Any], ...]:
    """The messages of one control cycle on `CYCLE_TOPICS` (state, reference, errors, control, timing), in that
    order; ``t`` in each is the flight clock ``t_flight_ns`` [s] (default ``t_ns``, see `CycleRecord`)."""
    t_ns, state, ref, out, phase, cmds, timing, exact_reference, t_flight_ns, measured = cycle
    t = (t_ns if t_flight_ns is None else t_flight_ns) * 1e-9
    p = state.p
    rp = ref.p
    e0, e1, e2 = rp[0] - p[0], rp[1] - p[1], rp[2] - p[2]
    reference = {
        "t": t,
        "phase": phase,
        "p": rp,
        "v": ref.v,
        "a": ref.a,
        "yaw": ref.yaw,
        "q_d": out.q_d,
        "w_d": out.w_d,
        "dw_d": out.dw_d,
    }
    if exact_reference:
        f = ref.f
        reference["yaw_rate"] = ref.yaw_rate
        reference["override"] = ref.q_d is not None
        reference["f"] = 0.0 if f is None else f
        reference["has_f"] = f is not None
    state_msg = {"t": t, "p": p, "v": state.v, "q": state.q, "w": state.w, "t_control": state.t}
    if measured is not None:
        state_msg["p_meas"], state_msg["v_meas"] = measured
    tau_des, tau = out.tau_des, out.tau
    return (
        state_msg,
        reference,
        {
            "t": t,
            "red_deg": math.degrees(out.red_err),
            "yaw_deg": math.degrees(out.yaw_err),
            "pos": (e0, e1, e2),
            "pos_norm": math.sqrt(e0 * e0 + e1 * e1 + e2 * e2),
        },
        {
            "t": t,
            "v_des": (out.f_des, *tau_des),
            "v_applied": (out.f, *tau),
            "u": out.u,
            "commands": cmds,
            "tilt_limited": bool(out.tilt_limited),
            "thrust_limited": bool(out.thrust_limited),
            "yaw_limited": bool(out.yaw_limited),
            "rates_sp": out.rates_sp,
        },
        {"t": t, **timing},
    )


def record_cycle(rec: TopicSink, cycle: CycleRecord) -> None:
    """Record one control cycle on ``rec`` at its log time ``t_ns`` [ns]: `cycle_messages` on `CYCLE_TOPICS`,
    and the pose (/tf, /setpoint at the reference position, /reference/path)."""
    t_ns = cycle.t_ns
    log = rec.log
    for topic, msg in zip(CYCLE_TOPICS, cycle_messages(cycle), strict=True):
        log(topic, t_ns, msg)
    rec.pose(t_ns, cycle.state.p, cycle.state.q, cycle.out.q_d, cycle.ref.p)
