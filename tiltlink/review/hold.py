"""The hold's numbers for ``tiltlink review``: the steady-state position error and the estimator's velocity at rest.

The *hold* is the last stretch of the ``scenario`` phase in which the reference stands still (the same position,
zero velocity): after a step, the time the vehicle should sit on its new set point. Over its last part (the last
:data:`TAIL_S` seconds, or its second half when it is shorter than twice that) the review reports

* the mean position error vector (reference minus estimate) and its norm: the steady-state error a PD position
  loop leaves when the state estimate errs (it balances a velocity bias ``b`` with ``e = kd b / kp``);
* the mean velocity the estimator reports and the rate at which its own position moves over the same time. A
  vehicle whose position stands still while it reports a speed (:data:`STILL_SPEED` and more, the position
  moving at under a quarter of it) has a biased velocity estimate: ``still_but_reports_speed``.

Bounded memory: the samples are summed into time buckets of :data:`BUCKET_S`, and only the buckets of the last
:data:`TAIL_S` seconds are kept.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["BUCKET_S", "STILL_SPEED", "TAIL_S", "HoldTracker"]

TAIL_S = 2.0  # [s] the hold's last part that the numbers are averaged over
BUCKET_S = 0.05  # [s]
STILL_SPEED = 0.05  # [m/s] a reported speed at rest above this is worth a line


@dataclass
class _Bucket:
    index: int
    n_err: int = 0
    err: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    n_vel: int = 0
    vel: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    first: tuple[float, Sequence[float]] | None = None  # (t, p) of the first state in the bucket
    last: tuple[float, Sequence[float]] | None = None


class HoldTracker:
    """Fed the reference, the position error and the state of each cycle in flight-time order."""

    def __init__(self) -> None:
        self.p_ref: tuple[float, ...] | None = None
        self.active = False
        self.t0 = 0.0  # [s] start of the current (or last) hold
        self.t1 = 0.0  # [s] its last sample
        self.buckets: deque[_Bucket] = deque()

    def reference(self, t: float, phase: str | None, p: Sequence[float], v: Sequence[float]) -> None:
        at_rest = phase == "scenario" and not any(v)
        if not at_rest:
            self.active = False
            return
        pt = tuple(p)
        if not self.active or pt != self.p_ref:
            self.active, self.p_ref, self.t0, self.t1 = True, pt, t, t
            self.buckets.clear()

    def _bucket(self, t: float) -> _Bucket:
        self.t1 = max(self.t1, t)
        k = math.floor((t - self.t0) / BUCKET_S)
        if not self.buckets or self.buckets[-1].index != k:
            self.buckets.append(_Bucket(k))
            keep = math.ceil(TAIL_S / BUCKET_S) + 1
            while self.buckets and self.buckets[0].index < k - keep:
                self.buckets.popleft()
        return self.buckets[-1]

    def error(self, t: float, pos: Sequence[float]) -> None:
        if self.active:
            b = self._bucket(t)
            b.n_err += 1
            for i in range(3):
                b.err[i] += pos[i]

    def state(self, t: float, p: Sequence[float], v: Sequence[float]) -> None:
        if self.active:
            b = self._bucket(t)
            b.n_vel += 1
            for i in range(3):
                b.vel[i] += v[i]
            if b.first is None:
                b.first = (t, p)
            b.last = (t, p)

    def summary(self) -> dict[str, Any]:
        """The hold's numbers (None where there was no hold)."""
        hold = self.t1 - self.t0 if self.p_ref is not None else None
        empty = {"hold_s": hold, "window_s": None, "pos_error_mean_xyz_m": None, "pos_error_mean_m": None,
                 "velocity_mean_xyz_m_s": None, "velocity_mean_m_s": None, "position_rate_m_s": None,
                 "still_but_reports_speed": None}  # fmt: skip
        if hold is None or not self.buckets:
            return empty
        tail = min(TAIL_S, 0.5 * hold)
        first = math.floor((hold - tail) / BUCKET_S)
        sel = [b for b in self.buckets if b.index >= first]
        n_err, n_vel = sum(b.n_err for b in sel), sum(b.n_vel for b in sel)
        out = dict(empty, window_s=[self.t0 + first * BUCKET_S, self.t1])
        if n_err:
            e = [sum(b.err[i] for b in sel) / n_err for i in range(3)]
            out.update(pos_error_mean_xyz_m=e, pos_error_mean_m=math.hypot(*e))
        states = [b for b in sel if b.first is not None and b.last is not None]
        if n_vel and states:
            v = [sum(b.vel[i] for b in sel) / n_vel for i in range(3)]
            (ta, pa), (tb, pb) = states[0].first, states[-1].last  # type: ignore[misc]
            rate = math.hypot(*(pb[i] - pa[i] for i in range(3))) / (tb - ta) if tb > ta else None
            speed = math.hypot(*v)
            still = rate is not None and speed > STILL_SPEED and rate < 0.25 * speed
            out.update(velocity_mean_xyz_m_s=v, velocity_mean_m_s=speed, position_rate_m_s=rate,
                       still_but_reports_speed=still)  # fmt: skip
        return out
