"""What the controller did, as numbers read from a flight log (``tiltlink review``; the table and the command
line are in ``tiltlink.review.report``).

The summary reads only what the log says (channels, schemas, metadata; `tiltlink.log.read`):

- duration; message rates and the largest gap per topic and per link message (``mavlink`` / ``zenoh``: by
  direction and message name, from either channel layout), and the largest gap of the offboard set-point stream
  against PX4's rule (more than 2 Hz, i.e. no gap over 0.5 s);
- loop timing: period mean, jitter (standard deviation), max and 99th percentile, late cycles, compute time,
  telemetry age;
- RMS and max of the reduced-attitude error, the yaw error and the position error [deg], [m], over the
  ``scenario`` phase of the mission (the whole log when the reference has no such phase);
- time to settle [s]: from the start of that window until the error stays inside its band
  (``--settle-pos`` [m], ``--settle-deg`` [deg]); null when it never does;
- the hold (`tiltlink.review.hold`): the steady-state position error over the hold's last part, and the velocity
  the estimator reports there against the rate its position moves (a still vehicle that reports speed);
- fraction of control cycles in which each allocation stage (tilt, thrust, yaw) constrained its input;
- per-motor time at u_min and at u_max [s];
- events (connect, arm, mode changes, failsafes, STATUSTEXT, warnings).

Bounded memory: the log is read once, a record at a time (`tiltlink.log.read.open_log`), and every number is
accumulated as it goes (`tiltlink.review.streams`, `tiltlink.log.stats`): sums, maxima, gap and settle
trackers, the events. Percentiles (loop period and compute p99) and the median gap (the last control
sample's duration) are exact up to 100 000 samples, then within 1 % (a fixed histogram); means and RMS are
compensated sums (equal to ``math.fsum`` to ~1e-15). What still grows: the events (a few per flight) and one
small table per topic and link message type. Assumed, as tiltlink writes them: flight times ``t`` come in
order, a cycle's reference before its errors, the metadata before the messages.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from tiltlink.log.read import LogFile, Record, loads, open_log
from tiltlink.log.schemas import LEVEL_NAMES
from tiltlink.log.stats import BoundedPercentiles, Moments
from tiltlink.log.wire_schema import WIRE_DIRECTIONS, WIRE_PROTOCOLS, split_wire_topic
from tiltlink.review.hold import HoldTracker
from tiltlink.review.streams import Errors, ErrorWindow, Gaps, SortedGaps

#: MAVLink messages that keep PX4's offboard mode alive (proof of life) or drive the simulator.
SETPOINT_MESSAGES = frozenset(
    {
        "SET_ATTITUDE_TARGET",
        "SET_ACTUATOR_CONTROL_TARGET",
        "SET_POSITION_TARGET_LOCAL_NED",
        "HIL_ACTUATOR_CONTROLS",
        "/fmu/in/offboard_control_mode",  # over Zenoh (uXRCE-DDS rules): PX4's offboard proof of life
    }
)
#: PX4 asks for offboard set points faster than 2 Hz: a gap above this loses offboard [s].
OFFBOARD_MAX_GAP_S = 0.5
#: topics whose first message's ``t`` gives the clock offset, in order of preference
_CLOCK_TOPICS = ("/tiltlink/state", "/tiltlink/timing", "/tiltlink/errors", "/tiltlink/control")
_DECODED = frozenset({*_CLOCK_TOPICS, "/tiltlink/reference", "/events"})

Summary = dict[str, Any]
#: called with (topic, decoded message) for every decoded message (the --plot series)
Listener = Callable[[str, dict[str, Any]], None]


def _float(meta: dict[str, str], key: str) -> float | None:
    try:
        return float(meta[key])
    except (KeyError, ValueError):
        return None


def file_order(log: LogFile) -> Iterator[Record]:
    """The messages of a log read whole (`tiltlink.log.read.read_log`), in file order."""
    streams = [zip(log.order[topic], (topic,) * len(raw), raw, strict=True) for topic, raw in log.raw.items() if raw]
    for _, topic, (t_ns, data, seq) in heapq.merge(*streams, key=lambda x: x[0]):
        yield topic, t_ns, data, seq


class Review:
    """The review's numbers of one log, accumulated message by message (`feed`) in bounded memory."""

    def __init__(
        self, log: LogFile, settle_pos_m: float = 0.05, settle_deg: float = 2.0, listener: Listener | None = None
    ) -> None:
        self.log = log
        self.listener = listener
        self.topics: dict[str, Gaps] = {}
        self.wire: dict[str, tuple[str, str] | None] = {}
        self.frames: dict[tuple[str, str], dict[str, Gaps]] = {}
        self.setpoints = SortedGaps(int(OFFBOARD_MAX_GAP_S * 1e9))
        self.first_t: dict[str, tuple[int, float]] = {}
        self.timing_n = 0
        self.late = 0
        self.periods, self.computes, self.ages = Moments(), Moments(), Moments()
        self.period_q, self.compute_q = BoundedPercentiles(), BoundedPercentiles()
        self.window = ErrorWindow(settle_pos_m, settle_deg)
        self.all_errors = Errors(settle_pos_m, settle_deg)
        self.settle_bands = (settle_pos_m, settle_deg)
        self.ref_first: float | None = None
        self.ref_last: float | None = None
        self.err_first: float | None = None
        self.err_last: float | None = None
        self.ctl_n = 0
        self.limited = {"tilt_limited": 0, "thrust_limited": 0, "yaw_limited": 0}
        self.u_limits: tuple[float, float, float] | None = None  # u_min, u_max, tolerance
        self.motors: list[tuple[Moments, Moments]] = []
        self.ctl_prev: tuple[float, list[bool], list[bool]] | None = None  # t, at min, at max of the previous
        self.ctl_gaps = BoundedPercentiles()
        self.ctl_total = Moments()
        self.events: list[tuple[int, dict[str, Any]]] = []
        self.hold = HoldTracker()

    def feed(self, topic: str, t_ns: int, data: bytes) -> None:
        """One message of ``topic`` at log time ``t_ns`` [ns] with its JSON payload."""
        g = self.topics.get(topic)
        if g is None:
            g = self.topics[topic] = Gaps()
        g.add(t_ns)
        wire = self.wire.get(topic, False)
        if wire is False:
            wire = self.wire[topic] = split_wire_topic(topic)
        if wire is not None:
            self._frame(wire, t_ns, loads(data))
            return
        if topic not in _DECODED:  # (/tf, /setpoint, /reference/path: counted only)
            return
        msg = loads(data)
        if topic in _CLOCK_TOPICS and topic not in self.first_t:
            self.first_t[topic] = (t_ns, float(msg["t"]))
        if topic == "/tiltlink/timing":
            self._timing(msg)
        elif topic == "/tiltlink/reference":
            t = msg["t"]
            if self.ref_first is None:
                self.ref_first = t
            self.ref_last = t
            if msg.get("phase") == "scenario":
                self.window.reference(t)
            self.hold.reference(t, msg.get("phase"), msg["p"], msg["v"])
        elif topic == "/tiltlink/state":
            self.hold.state(msg["t"], msg["p"], msg["v"])
        elif topic == "/tiltlink/errors":
            self._errors(msg)
        elif topic == "/tiltlink/control":
            self._control(msg)
        elif topic == "/events":
            self.events.append((t_ns, msg))
        if self.listener is not None:
            self.listener(topic, msg)

    def _frame(self, wire: tuple[str, str], t_ns: int, msg: dict[str, Any]) -> None:
        names = self.frames.setdefault(wire, {})
        name = str(msg.get("name"))
        g = names.get(name)
        if g is None:
            g = names[name] = Gaps()
        g.add(t_ns)
        if wire[1] == "out" and name in SETPOINT_MESSAGES:
            self.setpoints.add(t_ns)

    def _timing(self, m: dict[str, Any]) -> None:
        if self.timing_n:
            self.periods.add(m["period_s"])
            self.period_q.add(m["period_s"])
        self.timing_n += 1
        self.computes.add(m["compute_s"])
        self.compute_q.add(m["compute_s"])
        self.ages.add(m["telemetry_age_s"])
        self.late += bool(m["late"])

    def _errors(self, m: dict[str, Any]) -> None:
        t = m["t"]
        if self.err_first is None:
            self.err_first = t
        self.err_last = t
        args = (t, m["red_deg"], m["yaw_deg"], m["pos_norm"], m["pos"])
        self.all_errors.add(*args)
        self.window.add(*args)
        self.hold.error(t, m["pos"])

    def _control(self, m: dict[str, Any]) -> None:
        self.ctl_n += 1
        for k in self.limited:
            if m[k]:
                self.limited[k] += 1
        if self.ctl_n == 1:
            meta = self.log.tiltlink_metadata
            u_min, u_max = _float(meta, "u_min"), _float(meta, "u_max")
            if u_min is not None and u_max is not None:
                self.u_limits = (u_min, u_max, 1e-6 * max(u_max - u_min, 1e-9))
                self.motors = [(Moments(), Moments()) for _ in m["u"]]
        if self.u_limits is None:
            return
        u_min, u_max, tol = self.u_limits
        t, u = m["t"], m["u"]
        self._close_control(t)
        self.ctl_prev = (t, [x <= u_min + tol for x in u], [x >= u_max - tol for x in u])

    def _close_control(self, t_next: float | None) -> None:
        """Count the previous control sample's duration (to ``t_next``; None: the median gap)."""
        if self.ctl_prev is None:
            return
        t, lo, hi = self.ctl_prev
        if t_next is None:
            dt = self.ctl_gaps.median() or 0.0
        else:
            dt = t_next - t
            self.ctl_gaps.add(dt)
        self.ctl_total.add(dt)
        for (m_lo, m_hi), a, b in zip(self.motors, lo, hi, strict=False):
            if a:
                m_lo.add(dt)
            if b:
                m_hi.add(dt)
        self.ctl_prev = None

    # --- the result ----------------------------------------------------------------------------------------
    def _offset_s(self) -> float:
        """log_time [s] minus flight time t [s], from the first message that carries ``t``."""
        for topic in _CLOCK_TOPICS:
            if topic in self.first_t:
                t_ns, t = self.first_t[topic]
                return t_ns * 1e-9 - t
        span = self.log.time_range_ns
        return span[0] * 1e-9 if span else 0.0

    def summary(self) -> Summary:
        """All review numbers, as a JSON-ready dict (units in the key names); call after the last `feed`."""
        log = self.log
        meta = log.tiltlink_metadata
        offset = self._offset_s()
        span = log.time_range_ns
        out: Summary = {
            "file": str(log.path),
            "complete": log.complete,
            "warning": log.warning,
            "recovered_messages": log.message_count,
            "run": {
                k: meta.get(k) for k in ("scenario", "law", "allocation", "output", "version", "start_time", "log_time")
            },
            "duration_s": (span[1] - span[0]) * 1e-9 if span else 0.0,
        }
        rates: dict[str, Any] = {}
        for topic in log.raw:  # every declared channel, in declaration order
            table = self.topics.get(topic, Gaps()).table(offset)
            if topic == "/events":  # events are sporadic
                table["max_gap_s"] = table["max_gap_at_s"] = None
            rates[topic] = table
        out["rates"] = rates
        for protocol in WIRE_PROTOCOLS:
            out[protocol] = {
                d: {name: g.table(offset) for name, g in sorted(self.frames.get((protocol, d), {}).items())}
                for d in WIRE_DIRECTIONS
            }
        sp = self.setpoints
        gap = None if sp.gap is None else sp.gap * 1e-9
        out["offboard"] = {
            "setpoints": sp.count,
            "max_gap_s": gap,
            "max_gap_at_s": None if sp.gap is None else sp.gap_at * 1e-9 - offset,
            "gaps_over_0_5_s": sp.over,
            "ok": gap is not None and gap <= OFFBOARD_MAX_GAP_S,
        }
        n = self.timing_n
        out["loop"] = {
            "cycles": n,
            "period_mean_s": self.periods.mean(),
            "period_jitter_s": self.periods.pstdev(),
            "period_p99_s": self.period_q.percentile(99),
            "period_max_s": self.periods.max,
            "late_cycles": self.late,
            "late_fraction": self.late / n if n else None,
            "compute_mean_s": self.computes.mean(),
            "compute_p99_s": self.compute_q.percentile(99),
            "compute_max_s": self.computes.max,
            "telemetry_age_mean_s": self.ages.mean(),
            "telemetry_age_max_s": self.ages.max,
        }
        out["errors"], out["settle"] = self._error_tables()
        out["hold"] = self.hold.summary()
        nc = self.ctl_n
        out["allocation"] = {
            "cycles": nc,
            **{f"{k}_fraction": (c / nc if nc else None) for k, c in self.limited.items()},
        }
        self._close_control(None)
        total = self.ctl_total.total()
        motors = []
        for i, (lo, hi) in enumerate(self.motors):
            a, b = lo.total(), hi.total()
            motors.append(
                {
                    "motor": i + 1,
                    "at_min_s": a,
                    "at_max_s": b,
                    "at_min_fraction": a / total if total else None,
                    "at_max_fraction": b / total if total else None,
                }
            )
        u = self.u_limits
        out["saturation"] = {
            "u_min": u[0] if u else _float(meta, "u_min"),
            "u_max": u[1] if u else _float(meta, "u_max"),
            "motors": motors,
        }
        out["events"] = [
            {
                "t": round(t_ns * 1e-9 - offset, 9),
                "level": LEVEL_NAMES.get(int(m.get("level", 0)), "UNKNOWN"),
                "message": m.get("message", ""),
            }
            for t_ns, m in self.events
        ]
        return out

    def _error_tables(self) -> tuple[dict[str, Any], dict[str, Any]]:
        w = self.window
        if w.t0 is not None and w.t1 is not None:
            t0, t1, name, sel = w.t0, w.t1, "scenario", w.inside
        elif self.err_first is not None and self.err_last is not None:
            t0, t1, name, sel = self.err_first, self.err_last, "all", self.all_errors
        elif self.ref_first is not None and self.ref_last is not None:
            t0, t1, name, sel = self.ref_first, self.ref_last, "all", Errors(*self.settle_bands)
        else:
            t0, t1, name, sel = 0.0, 0.0, "none", Errors(*self.settle_bands)
        errors = {
            "window": name,
            "window_s": [t0, t1],
            "samples": sel.n,
            "red_rms_deg": sel.red.rms(),
            "red_max_deg": sel.red.max,
            "yaw_rms_deg": sel.yaw.rms(),
            "yaw_max_deg": sel.yaw.max,
            "pos_rms_m": sel.pos.rms(),
            "pos_max_m": sel.pos.max,
            "pos_rms_xyz_m": [m.rms() for m in sel.xyz] if sel.n else None,
            "red_max_all_deg": self.all_errors.red.max,
            "pos_max_all_m": self.all_errors.pos.max,
        }
        pos_band, att_band = self.settle_bands
        settle = {
            "pos_band_m": pos_band,
            "att_band_deg": att_band,
            **{f"{k}_s": sel.settle[k].seconds(t0) for k in ("pos", "red", "yaw")},
        }
        return errors, settle


def review_records(
    log: LogFile,
    records: Iterable[Record],
    settle_pos_m: float = 0.05,
    settle_deg: float = 2.0,
    listener: Listener | None = None,
) -> Summary:
    """The summary of a log from its messages in file order (one pass, bounded memory)."""
    r = Review(log, settle_pos_m, settle_deg, listener)
    feed = r.feed
    for topic, t_ns, data, _ in records:
        feed(topic, t_ns, data)
    return r.summary()


def summarize(source: LogFile | str | Path, settle_pos_m: float = 0.05, settle_deg: float = 2.0) -> Summary:
    """All review numbers for one log (a path: streamed from the file; a `LogFile` read whole: from memory)."""
    if isinstance(source, LogFile):
        return review_records(source, file_order(source), settle_pos_m, settle_deg)
    log, records = open_log(source)
    return review_records(log, records, settle_pos_m, settle_deg)


__all__ = ["OFFBOARD_MAX_GAP_S", "SETPOINT_MESSAGES", "Review", "Summary", "file_order", "review_records", "summarize"]
