"""Integral action for the position loop (48): beyond the paper, which flies a PD position loop.

Why: the PD loop (48) balances a constant error of the state estimate with a constant position error. A
velocity estimate biased by ``b`` while the vehicle is still, and a thrust axis ``δθ`` off, settle where
``e/σ² = (2ζ/σ - c/m) b + g δθ`` (c/m: the drag feed-forward of :mod:`tiltlink.control.position`, 0 on the
paper's vehicle): for the SIH quad-x's σ = 0.6 s, ζ = 0.9, c/m = 1 1/s a bias of 0.22 m/s alone holds the vehicle
0.16 m short of its set point. Two pure corrections remove it, each with its own state in
:class:`PositionIntegral` (passed in and returned: the controller keeps no state between steps):

* **velocity-bias observer** ``b̂``: the velocity estimate minus the rate of the position estimate, low-passed
  with ``bias_time``: ``db̂/dt = (v - ṗ - b̂)/T_b``, computed from position *differences* (``Δp``), so telemetry
  held over several cycles does no harm. (48) then damps ``v - b̂``. On a consistent estimate (``v = ṗ``, the
  built-in SITL's ideal state) ``b̂`` stays zero and the loop is the paper's PD exactly.
* **gated integral** ``i`` [m] of the position error, ``di/dt = ẽ/T_i`` per axis, added to the error of (48)
  (a set-point shift: ``p̈ = p̈_d + (2ζ/σ)(v_d - v + b̂) + (e + i)/σ²``). It removes what is left: force-like
  disturbances (a tilted thrust axis, a hover-thrust error). Anti-windup: an axis integrates only while the
  reference is at rest (``|v_d| < speed`` and ``p̈_d = 0``), its error is within ``zone`` and the position
  estimate moves slower than ``speed`` (its low-passed rate, again from differences, so a biased velocity
  estimate cannot hold the gate shut); ``i`` is clamped to ``±limit``. The speed gate is what keeps a step's
  approach out of the integral: integrating the approach's error is what makes a plain PI overshoot. The
  integrand is the error predicted ``lead · σ/ζ`` ahead, ``e - lead (σ/ζ) ṗ`` (σ/ζ: the envelope time constant
  of (48)'s decay), so a loop still converging adds nothing and one that is stuck adds all of its error; on the
  SIH quad-x this took the step's overshoot on a perfect state from 0.088 m (T_i = 2 s, |e| < 0.5 m gate alone)
  to 0.002 m. A reference jump does not reset it: what it learned (a tilt bias, a hover-thrust error) is still
  there after the step.

Time is the state's own clock (``VehicleState.t``): a step whose time went backwards or jumped by more than
``max_gap`` only re-anchors the differences, so a telemetry gap or a restarted flight clock integrates nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tiltlink.control.quat import Vec3
from tiltlink.control.reference import ZERO

__all__ = ["IntegralGains", "PositionIntegral", "update_integral"]


@dataclass(frozen=True)
class IntegralGains:
    """The integral's tuning (``[position]`` keys ``integral_*`` in a vehicle file; these are the defaults)."""

    time: float = 1.0  # T_i [s]: di/dt = e / T_i
    zone: float = 0.5  # [m] an axis integrates only while |e| < zone
    limit: float = 0.5  # [m] |i| <= limit per axis
    speed: float = 0.3  # [m/s] integrate only while the position moves slower than this and the reference rests
    rate_time: float = 0.2  # [s] low-pass of the position's rate for the speed gate
    lead: float = 1.0  # [-] integrate the error predicted lead · σ/ζ ahead: e - lead (σ/ζ) ṗ
    bias_time: float = 1.0  # [s] velocity-bias observer's time constant (0: no observer)
    bias_limit: float = 0.5  # [m/s] |b̂| <= bias_limit per axis
    max_gap: float = 0.1  # [s] a longer step between two states integrates nothing


@dataclass(frozen=True)
class PositionIntegral:
    """The position loop's integrator state, returned by each step and passed into the next."""

    i: Vec3 = ZERO  # [m] integral of the position error over T_i, per axis
    bias: Vec3 = ZERO  # [m/s] estimated velocity bias b̂
    rate: Vec3 = ZERO  # [m/s] low-passed rate of the position estimate (the speed gate)
    p: Vec3 | None = None  # [m] the last position seen (None: not anchored yet)
    t: float = -math.inf  # [s] the last state's time


def _clamp(x: float, lim: float) -> float:
    return -lim if x < -lim else (lim if x > lim else x)


def update_integral(
    s: PositionIntegral, g: IntegralGains, horizon: Vec3, t: float, p: Vec3, v: Vec3, p_d: Vec3, v_d: Vec3, a_d: Vec3
) -> PositionIntegral:
    """The integrator after the state (t [s], p [m], v [m/s]) with the reference (p_d, v_d, a_d); ``horizon``
    [s] per axis is (48)'s σ/ζ, the envelope time constant of its error's decay."""
    dt = t - s.t
    if s.p is None or not 0.0 < dt <= g.max_gap:
        return PositionIntegral(s.i, s.bias, s.rate, p, t)
    dp = (p[0] - s.p[0], p[1] - s.p[1], p[2] - s.p[2])
    kr = 1.0 / g.rate_time
    rate = tuple(r + kr * (d - dt * r) for r, d in zip(s.rate, dp, strict=True))
    if g.bias_time > 0.0:
        kb = 1.0 / g.bias_time
        bias = tuple(_clamp(b + kb * (dt * (vk - b) - d), g.bias_limit) for b, vk, d in zip(s.bias, v, dp, strict=True))
    else:
        bias = ZERO
    speed = math.sqrt(rate[0] ** 2 + rate[1] ** 2 + rate[2] ** 2)
    ref_speed = math.sqrt(v_d[0] ** 2 + v_d[1] ** 2 + v_d[2] ** 2)
    at_rest = speed < g.speed and ref_speed < g.speed and a_d == ZERO
    i = s.i
    if at_rest:
        ki = dt / g.time
        i = tuple(
            _clamp(ik + ki * (pd - pk - g.lead * hk * rk), g.limit) if abs(pd - pk) < g.zone else ik
            for ik, pd, pk, rk, hk in zip(s.i, p_d, p, rate, horizon, strict=True)
        )
    return PositionIntegral(i, bias, rate, p, t)  # type: ignore[arg-type]
