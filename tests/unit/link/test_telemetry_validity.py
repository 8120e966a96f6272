"""Validity is per group (attitude, rates, position/velocity) and per sample: a rejected sample is never stored
where the law reads it, and only a good sample of the same group makes that group usable again."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from tiltlink.link.state import TelemetryState
from tiltlink.wire.frames import body_frd_to_flu, quat_ned_frd_to_nwu_flu, vec_ned_to_nwu

LEVEL = (1.0, 0.0, 0.0, 0.0)
ZERO = (0.0, 0.0, 0.0)


def test_a_good_attitude_sample_does_not_clear_a_bad_position() -> None:
    s = TelemetryState(max_age=10)
    s.attitude(LEVEL, ZERO)
    s.stamp_attitude(1.0, 1.0)
    s.position((0, 0, -1), ZERO)
    s.stamp_position(1.0, 1.0)
    s.position((1e31, 1e31, -1e31), ZERO)
    s.stamp_position(1.01, 1.01)
    assert "position beyond 10000 m" in (s.problem(1.01) or "")
    s.attitude(LEVEL, ZERO)
    s.stamp_attitude(1.02, 1.02)
    assert "position beyond 10000 m" in (s.problem(1.02) or ""), "the position group is still bad"
    assert s.p == (0.0, 0.0, 1.0), "the rejected position was never stored"
    s.position((0, 0, -1.1), ZERO)
    s.stamp_position(1.03, 1.03)
    assert s.problem(1.03) is None and s.p == (0.0, 0.0, 1.1)


def test_bad_rates_from_their_own_source_stay_bad_until_good_rates_come() -> None:
    s = TelemetryState(max_age=10)
    s.attitude(LEVEL, (0.1, 0.0, 0.0))
    s.stamp_attitude(1.0, 1.0)
    s.position(ZERO, ZERO)
    s.stamp_position(1.0, 1.0)
    s.rates((math.nan, 0.0, 0.0))
    assert "body rates not finite" in (s.problem(1.0) or "") and s.w == (0.1, 0.0, 0.0)
    s.position(ZERO, ZERO)
    s.stamp_position(1.01, 1.01)
    assert s.problem(1.01) is not None
    s.rates((0.2, 0.0, 0.0))
    assert s.problem(1.01) is None and s.w == (0.2, 0.0, 0.0)


# -- property: any interleaving of good and bad samples -----------------------------------------------------------
_small = st.floats(-5.0, 5.0, allow_nan=False)
_vec = st.tuples(_small, _small, _small)
_angle = st.floats(-3.0, 3.0, allow_nan=False)
_unit = _angle.map(lambda a: (math.cos(a / 2), 0.0, 0.0, math.sin(a / 2)))  # a yaw: unit length
_huge = st.sampled_from([1e31, -2e4, math.nan, math.inf])
_bad_vec = st.tuples(_huge, _small, _small).flatmap(lambda v: st.permutations(v).map(tuple))
_bad_rates = st.tuples(st.sampled_from([40.0, -1e6, math.nan]), _small, _small)
_bad_quat = st.sampled_from([(2.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 0.0), (0.5, 0.5, 0.0, 0.0)])
_time = st.sampled_from(["ok", "jump", "back"])  # a message time that is fine, an hour ahead, a second back

_sample = st.one_of(
    st.tuples(st.just("attitude"), st.one_of(_unit, _bad_quat), st.one_of(_vec, _bad_rates), _time),
    st.tuples(st.just("rates"), st.one_of(_vec, _bad_rates), st.none(), st.none()),
    st.tuples(st.just("position"), st.one_of(_vec, _bad_vec), st.one_of(_vec, _bad_vec), _time),
)


def _good_vec(v: tuple, lim: float) -> bool:
    return all(math.isfinite(x) and -lim <= x <= lim for x in v)


def _good_quat(q: tuple) -> bool:
    return all(math.isfinite(x) for x in q) and abs(math.sqrt(sum(x * x for x in q)) - 1.0) <= 1e-3


class _Model:
    """What the state must hold: per group the newest good value and whether its newest sample was bad."""

    def __init__(self) -> None:
        self.q, self.w, self.p, self.v = LEVEL, ZERO, ZERO, ZERO
        self.bad = {"attitude": False, "rates": False, "position": False}
        self.n = {"attitude": 0, "position": 0}

    def take(self, kind: str, a: tuple, b: tuple | None, when: str | None) -> None:
        if kind == "rates":
            self._rates(a)
            return
        self.n[kind] += 1
        if when != "ok":  # a jumped time: the sample is not kept, its group is bad
            self.bad[kind] = True
            return
        if kind == "attitude":
            self.bad["attitude"] = not _good_quat(a)
            if not self.bad["attitude"]:
                self.q = quat_ned_frd_to_nwu_flu(a)
            self._rates(b)
        else:
            ok = _good_vec(a, 1e4) and _good_vec(b, 100.0)
            self.bad["position"] = not ok
            if ok:
                self.p, self.v = vec_ned_to_nwu(a), vec_ned_to_nwu(b)

    def _rates(self, w: tuple) -> None:
        self.bad["rates"] = not _good_vec(w, 35.0)
        if not self.bad["rates"]:
            self.w = body_frd_to_flu(w)

    def usable(self) -> bool:
        return all(self.n.values()) and not any(self.bad.values())


@settings(max_examples=300, deadline=None)
@given(st.lists(_sample, max_size=40))
def test_no_interleaving_of_good_and_bad_samples_exposes_a_rejected_value(samples: list) -> None:
    s = TelemetryState(max_age=10.0)
    model = _Model()
    t = 1.0
    for kind, a, b, when in samples:
        t += 0.01
        if kind != "rates" and not model.n[kind]:
            when = "ok"  # the first message time of a group is the one later ones are judged against
        stamp = {"ok": t, "jump": t + 3600.0, "back": t - 1.0}.get(when or "ok", t)
        if kind == "attitude":
            s.attitude(a, b)
            s.stamp_attitude(stamp, t)
        elif kind == "position":
            s.position(a, b)
            s.stamp_position(stamp, t)
        else:
            s.rates(a)
        model.take(kind, a, b, when)
        assert (s.q, s.w, s.p, s.v) == (model.q, model.w, model.p, model.v), "only good samples are stored"
        prob = s.problem(t)
        assert (prob is None) == model.usable(), prob
        if prob is None:  # what the controller would read: all from good samples
            assert _good_quat(s.q) and _good_vec(s.w, 35.0) and _good_vec(s.p, 1e4) and _good_vec(s.v, 100.0)


def _fresh(max_age: float, max_position_age: float, t_att: float, t_pos: float) -> TelemetryState:
    s = TelemetryState(max_age=max_age, max_position_age=max_position_age)
    s.attitude(LEVEL, ZERO)
    s.stamp_attitude(t_att, t_att)
    s.position(ZERO, ZERO)
    s.stamp_position(t_pos, t_pos)
    return s


def test_the_position_group_has_its_own_staleness_limit() -> None:
    """A loaded autopilot sent LOCAL_POSITION_NED at 60 Hz with gaps past 50 ms: a 54 ms old position is used,
    a 54 ms old attitude is not, and a position past its own 100 ms limit is stale."""
    s = _fresh(0.05, 0.1, t_att=1.054, t_pos=1.0)
    assert s.problem(1.054) is None
    assert s.problem(1.054, lockstep=True) is None  # lockstep: the position group lags the newest by 54 ms
    prob = s.problem(1.101)
    assert prob is not None and "position telemetry stale" in prob and "limit 100 ms" in prob
    assert "position telemetry stale" in (s.problem(1.101, lockstep=True) or "")
    s = _fresh(0.05, 0.1, t_att=1.0, t_pos=1.054)
    prob = s.problem(1.054)
    assert prob is not None and "attitude telemetry stale" in prob and "limit 50 ms" in prob
    assert "attitude telemetry stale" in (s.problem(1.054, lockstep=True) or "")


def test_the_position_limit_is_never_tighter_than_the_attitude_limit() -> None:
    s = _fresh(0.25, 0.1, t_att=1.2, t_pos=1.0)
    assert s.problem(1.2) is None
    assert "position telemetry stale (260 ms old, limit 250 ms)" in (s.problem(1.26) or "")
    s.max_age = 1.0  # widened later (as a test of a slow fake PX4 does)
    assert s.problem(1.26) is None


def test_a_delayed_position_is_judged_by_its_own_limit_on_the_sample_clock() -> None:
    s = _fresh(0.05, 0.1, t_att=1.0, t_pos=1.0)
    s.clock.offset = 0.0  # the autopilot's clock is ours
    s.stamp_attitude(1.09, 1.1)  # arrived now, sampled 10 ms ago
    s.stamp_position(1.02, 1.1)  # arrived now, sampled 80 ms ago
    assert s.problem(1.1) is None
    assert "position telemetry stale by its sample time" in (s.problem(1.125) or "")
