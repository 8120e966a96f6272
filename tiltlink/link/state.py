"""The vehicle's newest state as the bridge sees it, in the paper's frames, with staleness and validity checks.

Link-neutral: a link's decoder (MAVLink: ``tiltlink.link.mavlink.telemetry``) feeds PX4's NED/FRD numbers into
``attitude`` and ``position``, which convert them once through ``tiltlink.wire.frames``. Each group keeps the
message's own time [s] (the peer's clock; the flight clock in lockstep) and its arrival time [s, the link's
monotonic clock].

``problem(now)`` says why the newest data must not be used for control (None when it may): missing, too old
(in real time by its arrival time and, once the autopilot's clock offset is known (``clock``, a
``tiltlink.link.clock.ClockOffset`` the link feeds, MAVLink: TIMESYNC), by its sample time mapped onto our clock,
so a delayed link is flagged too), not finite, beyond the plausibility limits (``TelemetryLimits``), a
quaternion that is not unit length, or a message time that jumped (backwards, or further ahead than the time since
the previous sample plus ``JUMP_S``; a sample up to ``REORDER_S`` older than the newest one was merely
reordered on the way and is dropped without a problem). Neither a rejected value nor a jumped time is kept (so
neither reaches the law or becomes anyone's clock), and the group it belongs to stays bad until a good sample of
that same group arrives.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from tiltlink.link.clock import ClockOffset
from tiltlink.wire.frames import Quat, Vec3, body_frd_to_flu, quat_ned_frd_to_nwu_flu, vec_ned_to_nwu

#: [s] a sample at most this much older than the newest was reordered on the way: dropped, not a problem
REORDER_S = 0.1
#: [s] a message time may run ahead of the arrival clock by this much between two samples (PX4's clock vs ours)
JUMP_S = 1.0


_OK, _REORDERED, _JUMPED = "ok", "reordered", "jumped"
#: the groups whose validity is judged separately, sample by sample (``TelemetryState.bad``)
GROUPS = ("attitude", "rates", "position")


def _time_verdict(t: float, prev: float, arr_prev: float, now: float) -> str:
    """A sample's message time ``t`` against the newest one kept (``prev``, arrived at ``arr_prev``): a little
    older (within REORDER_S) is a reordered sample, further back or ahead by more than the arrival gap + JUMP_S a
    jump; else fine."""
    if prev - REORDER_S <= t < prev - 1e-6:
        return _REORDERED
    if prev != -math.inf and not (prev - 1e-6 <= t <= prev + (now - arr_prev) + JUMP_S):
        return _JUMPED
    return _OK


class TelemetryLimits(NamedTuple):
    """Plausibility bounds; telemetry beyond them is rejected like non-finite telemetry."""

    position: float = 1.0e4  # [m] |x|, |y|, |z| from the origin of PX4's local frame
    speed: float = 100.0  # [m/s] per axis
    body_rate: float = 35.0  # [rad/s] per axis (2000 deg/s, a typical gyro's range)


def finite(xs: tuple[float, ...]) -> bool:
    """All finite (a sum is NaN/inf when any term is; a finite overflow to inf also counts as invalid)."""
    return math.isfinite(sum(xs))


class TelemetryState:
    """The newest attitude/rates and position/velocity of the vehicle, in the paper's frames (NWU/FLU).

    ``max_age`` [s]: older attitude/rates are stale. ``max_position_age`` [s]: older position/velocity is stale,
    never a tighter limit than ``max_age``: the position loop's time scale is about a second and PX4's estimator
    publishes the position at up to ~120 Hz, so a position sample may be older than an attitude one (a loaded
    autopilot sent LOCAL_POSITION_NED at 60 Hz with gaps past 50 ms). ``unit_tol`` [-]: allowed | |q| - 1 |.

    Validity is per group (attitude ``q``, body rates ``w``, position/velocity ``p``/``v``) and per sample: a
    rejected sample is never stored (``q``, ``w``, ``p``, ``v`` keep the last good values), its reason stays in
    ``bad`` under its group, and only a good sample of that same group clears it. So a good attitude sample
    after an estimator blow-up of the position (1e31 m) does not make the state usable again: the position stays
    bad, ``problem`` says so, and the bridge's safety gate holds the last safe command as for stale data.
    """

    def __init__(
        self,
        max_age: float = 0.05,
        unit_tol: float = 1e-3,
        limits: TelemetryLimits | None = None,
        max_position_age: float = 0.1,
    ) -> None:
        self.max_age = float(max_age)
        self.max_position_age = float(max_position_age)
        self.unit_tol = float(unit_tol)
        self.limits = limits or TelemetryLimits()
        self.q: Quat = (1.0, 0.0, 0.0, 0.0)
        self.w: Vec3 = (0.0, 0.0, 0.0)
        self.p: Vec3 = (0.0, 0.0, 0.0)
        self.v: Vec3 = (0.0, 0.0, 0.0)
        self.t_att = -math.inf  # message time [s]
        self.t_pos = -math.inf
        self.t_clock = -math.inf  # newest simulator step time seen [s] (lockstep tick)
        self.arr_att = -math.inf  # arrival [s] on the link's clock
        self.arr_pos = -math.inf
        self.n_att = 0
        self.n_pos = 0
        self.t_att_first = math.nan  # message time of the first sample [s]
        self.t_pos_first = math.nan
        #: why the newest sample of each group was rejected ("" = fine), one entry per group in GROUPS
        self.bad: dict[str, str] = dict.fromkeys(GROUPS, "")
        self.clock = ClockOffset()  # the peer's clock against ours (real time; fed by the link)
        self.out_of_order = 0  # samples older than the newest (reordered on the way): dropped, not a problem
        # what a reordered or jumped sample undoes: the group's values and flags before it was taken
        self._undo_att: tuple = (self.q, self.w, "", "")
        self._undo_pos: tuple = (self.p, self.v, "")
        self._init_source()

    def _init_source(self) -> None:
        """The fields of a telemetry source (a subclass that decodes one protocol's messages), set up last in
        ``__init__``; here: none."""

    @property
    def t_now(self) -> float:
        """The flight clock [s]: the newest attitude time, or the simulator's newest step time if later."""
        return self.t_clock if self.t_clock > self.t_att else self.t_att

    @property
    def have_attitude(self) -> bool:
        return self.n_att > 0

    @property
    def have_position(self) -> bool:
        return self.n_pos > 0

    def _rates_verdict(self, w: Vec3) -> str:
        """Why body rates ``w`` [rad/s] are rejected ("" = fine)."""
        lim = self.limits.body_rate
        if not finite(w):
            return "body rates not finite"
        if not (-lim <= w[0] <= lim and -lim <= w[1] <= lim and -lim <= w[2] <= lim):
            return f"body rates beyond {lim:g} rad/s"
        return ""

    def attitude(self, q_ned: Quat, w_frd: Vec3) -> None:
        """Take an attitude quaternion (w, x, y, z; body FRD -> NED) and body rates FRD [rad/s]; each part is
        stored only when it is valid."""
        q = quat_ned_frd_to_nwu_flu(q_ned)
        w = body_frd_to_flu(w_frd)
        bad = self.bad
        self._undo_att = (self.q, self.w, bad["attitude"], bad["rates"])
        if not finite(q):
            why = "attitude not finite"
        else:
            n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            why = "" if abs(n - 1.0) <= self.unit_tol else f"attitude quaternion not unit (|q| = {n:.4g})"
        bad["attitude"] = why
        if not why:
            self.q = q
        self._take_rates(w)
        self.n_att += 1

    def rates(self, w_frd: Vec3) -> None:
        """Take body rates FRD [rad/s] from a separate, faster source (not an attitude sample: no new cycle)."""
        self._take_rates(body_frd_to_flu(w_frd))

    def _take_rates(self, w: Vec3) -> None:
        why = self.bad["rates"] = self._rates_verdict(w)
        if not why:
            self.w = w

    def position(self, p_ned: Vec3, v_ned: Vec3) -> None:
        """Take a position [m] and velocity [m/s], both NED; stored only when both are valid."""
        p, v = vec_ned_to_nwu(p_ned), vec_ned_to_nwu(v_ned)
        self._undo_pos = (self.p, self.v, self.bad["position"])
        lp, lv = self.limits.position, self.limits.speed
        if not (finite(p) and finite(v)):
            why = "position or velocity not finite"
        elif not (-lp <= p[0] <= lp and -lp <= p[1] <= lp and -lp <= p[2] <= lp):
            why = f"position beyond {lp:g} m"
        elif not (-lv <= v[0] <= lv and -lv <= v[1] <= lv and -lv <= v[2] <= lv):
            why = f"velocity beyond {lv:g} m/s"
        else:
            why = ""
            self.p, self.v = p, v
        self.bad["position"] = why
        self.n_pos += 1

    def take_attitude(self, q_ned: Quat, w_frd: Vec3, t: float, now: float) -> None:
        """One attitude sample in one call: ``attitude(q_ned, w_frd)`` then ``stamp_attitude(t, now)``, with the
        same outcome (values, ``bad``, counts; tested against the pair) in a fraction of the calls: the links'
        hot path. The frame conversion is ``tiltlink.wire.frames``' (w, x, -y, -z) and (x, -y, -z), written out."""
        prev, arr_prev = self.t_att, self.arr_att
        if not (prev - 1e-6 <= t <= prev + (now - arr_prev) + JUMP_S):  # else fine (``_time_verdict``)
            verdict = _time_verdict(t, prev, arr_prev, now)
            if verdict is not _OK:
                self._refuse_attitude(verdict, t)
                return
        isfinite = math.isfinite
        bad = self.bad
        q0, q1, q2, q3 = q_ned[0], q_ned[1], -q_ned[2], -q_ned[3]
        if not isfinite(q0 + q1 + q2 + q3):
            bad["attitude"] = "attitude not finite"
        else:
            n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
            if abs(n - 1.0) <= self.unit_tol:
                bad["attitude"] = ""
                self.q = (q0, q1, q2, q3)
            else:
                bad["attitude"] = f"attitude quaternion not unit (|q| = {n:.4g})"
        wx, wy, wz = w_frd[0], -w_frd[1], -w_frd[2]
        lim = self.limits.body_rate
        if not isfinite(wx + wy + wz):
            bad["rates"] = "body rates not finite"
        elif -lim <= wx <= lim and -lim <= wy <= lim and -lim <= wz <= lim:
            bad["rates"] = ""
            self.w = (wx, wy, wz)
        else:
            bad["rates"] = f"body rates beyond {lim:g} rad/s"
        self.n_att += 1
        self.t_att, self.arr_att = t, now
        if self.t_att_first != self.t_att_first:  # NaN: the first sample
            self.t_att_first = t

    def _refuse_attitude(self, verdict: str, t: float) -> None:
        """``take_attitude``'s sample with a time ``_time_verdict`` refused: nothing of it is kept."""
        if verdict is _REORDERED:
            self.out_of_order += 1
        else:
            self.n_att += 1  # a jumped sample counts as taken (``attitude`` then ``stamp_attitude``)
            self.bad["attitude"] = f"attitude timestamp jumped by {t - self.t_att:+.3g} s"

    def take_position(self, p_ned: Vec3, v_ned: Vec3, t: float, now: float) -> None:
        """One position sample in one call: ``position(p_ned, v_ned)`` then ``stamp_position(t, now)``, with the
        same outcome (tested against the pair); NED -> NWU is (x, -y, -z)."""
        prev, arr_prev = self.t_pos, self.arr_pos
        if not (prev - 1e-6 <= t <= prev + (now - arr_prev) + JUMP_S):
            verdict = _time_verdict(t, prev, arr_prev, now)
            if verdict is not _OK:
                if verdict is _REORDERED:
                    self.out_of_order += 1
                else:
                    self.n_pos += 1
                    self.bad["position"] = f"position timestamp jumped by {t - prev:+.3g} s"
                return
        px, py, pz = p_ned[0], -p_ned[1], -p_ned[2]
        vx, vy, vz = v_ned[0], -v_ned[1], -v_ned[2]
        lim = self.limits
        lp, lv = lim.position, lim.speed
        isfinite = math.isfinite
        if not (isfinite(px + py + pz) and isfinite(vx + vy + vz)):
            why = "position or velocity not finite"
        elif not (-lp <= px <= lp and -lp <= py <= lp and -lp <= pz <= lp):
            why = f"position beyond {lp:g} m"
        elif not (-lv <= vx <= lv and -lv <= vy <= lv and -lv <= vz <= lv):
            why = f"velocity beyond {lv:g} m/s"
        else:
            why = ""
            self.p, self.v = (px, py, pz), (vx, vy, vz)
        self.bad["position"] = why
        self.n_pos += 1
        self.t_pos, self.arr_pos = t, now
        if self.t_pos_first != self.t_pos_first:
            self.t_pos_first = t

    def reject(self, group: str, why: str) -> None:
        """Mark ``group`` (one of GROUPS) bad for a reason found outside this state (e.g. a frame the link
        cannot convert); the next good sample of that group clears it."""
        self.bad[group] = why

    def stamp_attitude(self, t: float, now: float) -> None:
        """The attitude sample just taken has message time ``t`` [s] and arrived at ``now`` [s]."""
        verdict = _time_verdict(t, self.t_att, self.arr_att, now)
        if verdict is _OK:
            self.t_att, self.arr_att = t, now
            if self.t_att_first != self.t_att_first:  # NaN: the first sample
                self.t_att_first = t
            return
        bad = self.bad
        self.q, self.w, bad["attitude"], bad["rates"] = self._undo_att  # the sample is not kept
        if verdict is _REORDERED:  # a little older than the newest: reordered on the way, dropped
            self.n_att -= 1
            self.out_of_order += 1
        else:
            bad["attitude"] = f"attitude timestamp jumped by {t - self.t_att:+.3g} s"

    def stamp_position(self, t: float, now: float) -> None:
        """The position sample just taken has message time ``t`` [s] and arrived at ``now`` [s]."""
        verdict = _time_verdict(t, self.t_pos, self.arr_pos, now)
        if verdict is _OK:
            self.t_pos, self.arr_pos = t, now
            if self.t_pos_first != self.t_pos_first:
                self.t_pos_first = t
            return
        self.p, self.v, self.bad["position"] = self._undo_pos
        if verdict is _REORDERED:
            self.n_pos -= 1
            self.out_of_order += 1
        else:
            self.bad["position"] = f"position timestamp jumped by {t - self.t_pos:+.3g} s"

    def note_first_samples(self) -> None:
        """Remember the message time of the first attitude and position sample (for ``flight_rates``); the
        stamps do it, this is for a state fed without them."""
        if self.t_att_first != self.t_att_first and self.n_att:  # NaN: first sample
            self.t_att_first = self.t_att
        if self.t_pos_first != self.t_pos_first and self.n_pos:
            self.t_pos_first = self.t_pos

    def flight_rates(self) -> dict[str, float]:
        """Attitude and position samples per second of the peer's clock [Hz] (lockstep: per simulated s)."""
        out = {}
        for name, n, t0, t1 in (
            ("attitude", self.n_att, self.t_att_first, self.t_att),
            ("position", self.n_pos, self.t_pos_first, self.t_pos),
        ):
            span = t1 - t0
            out[name] = round((n - 1) / span, 1) if n > 1 and span > 0 else 0.0
        return out

    def problem(self, now: float, lockstep: bool = False) -> str | None:
        """Why the newest telemetry must not be used for control at ``now``, or None.

        Real time: ``now`` is on the arrival clock and each group must be younger than its limit (attitude
        ``max_age``, position ``max_position_age``). Lockstep: ``now`` is the newest message time and each group
        must lag it by at most its limit.
        """
        if not self.n_att:
            return "no attitude telemetry yet"
        if not self.n_pos:
            return "no position telemetry yet"
        bad = self.bad
        why = bad["attitude"] or bad["rates"] or bad["position"]
        if why:
            return why
        q, w, p, v = self.q, self.w, self.p, self.v
        isfinite = math.isfinite  # ``finite`` of each, written out (the check runs every cycle)
        if not (
            isfinite(q[0] + q[1] + q[2] + q[3])
            and isfinite(w[0] + w[1] + w[2])
            and isfinite(p[0] + p[1] + p[2])
            and isfinite(v[0] + v[1] + v[2])
        ):
            return "telemetry not finite"
        t_att, t_pos = (self.t_att, self.t_pos) if lockstep else (self.arr_att, self.arr_pos)
        stale = self._stale(now - t_att, now - t_pos)
        if stale:
            which, age, limit = stale
            return f"{which} telemetry stale ({age * 1e3:.0f} ms old, limit {limit * 1e3:.0f} ms)"
        offset = self.clock.offset
        if offset is not None and not lockstep:
            stale = self._stale(now - (self.t_att + offset), now - (self.t_pos + offset))
            if stale:
                which, age, limit = stale
                hint = " (is the autopilot's TIMESYNC clock its telemetry clock?)" if age > 10.0 else ""
                return (
                    f"{which} telemetry stale by its sample time ({age * 1e3:.0f} ms old on the autopilot's clock, "
                    f"limit {limit * 1e3:.0f} ms: a delayed link){hint}"
                )
        return None

    def _stale(self, att_age: float, pos_age: float) -> tuple[str, float, float] | None:
        """The group past its limit (the attitude first), its age [s] and limit [s]; None when both are fresh."""
        max_age = self.max_age
        if not att_age <= max_age:
            return "attitude", att_age, max_age
        if pos_age <= max_age:  # (the limit below is never tighter)
            return None
        limit = max(max_age, self.max_position_age)  # (max_age may be widened after construction)
        if not pos_age <= limit:
            return "position", pos_age, limit
        return None

    def sample_age(self, now: float) -> float:
        """Age [s] of the older group at ``now`` by its sample time on our clock (NaN before a clock offset)."""
        offset = self.clock.offset
        return math.nan if offset is None else now - (min(self.t_att, self.t_pos) + offset)

    def age(self, now: float) -> float:
        """Age [s] of the older of the two groups at ``now`` (link's clock)."""
        return now - min(self.arr_att, self.arr_pos)


__all__ = ["GROUPS", "JUMP_S", "REORDER_S", "TelemetryLimits", "TelemetryState", "finite"]
