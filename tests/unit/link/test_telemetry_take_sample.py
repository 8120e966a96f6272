"""``TelemetryState.take_attitude`` / ``take_position`` (the links' one-call hot path) against the reference pair
``attitude`` + ``stamp_attitude`` / ``position`` + ``stamp_position``: the same state after any sequence of
samples, good or bad (non-finite, non-unit, beyond the limits, reordered, jumped, first)."""

from __future__ import annotations

import math
import random

import pytest

from tiltlink.link.state import TelemetryState

_FIELDS = ("q", "w", "p", "v", "t_att", "t_pos", "arr_att", "arr_pos", "n_att", "n_pos", "t_att_first",
           "t_pos_first", "bad", "out_of_order")  # fmt: skip


def _snapshot(s: TelemetryState) -> dict:
    return {k: repr(getattr(s, k)) for k in _FIELDS}  # repr: NaN equals NaN


def _value(rng: random.Random, scale: float) -> float:
    r = rng.random()
    if r < 0.03:
        return math.nan
    if r < 0.06:
        return rng.choice((math.inf, -math.inf))
    if r < 0.1:
        return rng.uniform(-100.0, 100.0) * scale  # beyond the limits
    return rng.uniform(-1.0, 1.0) * scale


def _quat(rng: random.Random) -> tuple[float, float, float, float]:
    r = rng.random()
    if r < 0.05:
        return (math.nan, 0.0, 0.0, 1.0)
    q = [rng.gauss(0.0, 1.0) for _ in range(4)]
    n = math.sqrt(sum(x * x for x in q))
    k = 1.0 if r > 0.15 else rng.choice((0.99, 1.0005, 1.2))  # not unit now and then (some within tolerance)
    return tuple(k * x / n for x in q)  # type: ignore[return-value]


def _time(rng: random.Random, t: float) -> float:
    r = rng.random()
    if r < 0.05:
        return t - rng.uniform(0.0, 0.1)  # reordered
    if r < 0.08:
        return t - rng.uniform(0.2, 5.0)  # back in time: a jump
    if r < 0.11:
        return t + rng.uniform(2.0, 50.0)  # ahead: a jump
    if r < 0.12:
        return math.nan
    return t + rng.uniform(0.0, 0.02)


@pytest.mark.parametrize("seed", range(20))
def test_take_equals_the_reference_pair(seed: int) -> None:
    rng = random.Random(seed)
    fast, ref = TelemetryState(), TelemetryState()
    t_att = t_pos = now = rng.uniform(0.0, 100.0)
    for _ in range(400):
        now += rng.uniform(0.0, 0.02)
        if rng.random() < 0.6:
            t_att = _time(rng, t_att)
            q, w = _quat(rng), tuple(_value(rng, 30.0) for _ in range(3))
            fast.take_attitude(q, w, t_att, now)  # type: ignore[arg-type]
            ref.attitude(q, w)  # type: ignore[arg-type]
            ref.stamp_attitude(t_att, now)
            if not math.isfinite(t_att):
                t_att = now
        else:
            t_pos = _time(rng, t_pos)
            p, v = tuple(_value(rng, 1e3) for _ in range(3)), tuple(_value(rng, 10.0) for _ in range(3))
            fast.take_position(p, v, t_pos, now)  # type: ignore[arg-type]
            ref.position(p, v)  # type: ignore[arg-type]
            ref.stamp_position(t_pos, now)
            if not math.isfinite(t_pos):
                t_pos = now
        assert _snapshot(fast) == _snapshot(ref)
        assert fast.problem(now) == ref.problem(now)
        assert fast.problem(max(fast.t_att, fast.t_pos), lockstep=True) == ref.problem(
            max(ref.t_att, ref.t_pos), lockstep=True
        )


def test_a_jumped_attitude_is_not_kept_and_stays_bad() -> None:
    s = TelemetryState()
    s.take_attitude((1.0, 0.0, 0.0, 0.0), (0.1, 0.0, 0.0), 1.0, 10.0)
    s.take_attitude((0.0, 1.0, 0.0, 0.0), (0.2, 0.0, 0.0), 30.0, 10.01)
    assert s.q == (1.0, 0.0, 0.0, 0.0) and s.w == (0.1, 0.0, 0.0)
    assert s.bad["attitude"].startswith("attitude timestamp jumped")
    assert s.problem(10.01) is not None
