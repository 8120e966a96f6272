"""PX4's state estimate as the SITL's autopilot role reports it: the true state plus the slowly varying errors PX4's
EKF2 shows on its SIH simulator, seeded and stepped with the physics.

Flown on PX4 with SIH, the EKF reported vx = +0.22 to +0.31 m/s while the vehicle hovered still and put the
thrust axis about 0.95 deg off, for seconds at a time; a controller that trusts the estimate balances those errors
with a steady position error. The sizes below follow from SIH's IMU noise being several times what EKF2 assumes
(derivation in docs/sitl.md, "The autopilot's state estimate"):

- velocity bias ``dv`` [m/s, world]: a first-order Gauss-Markov process per axis (standard deviation
  :attr:`EstimatorParams.velocity_bias_sd`, correlation time :attr:`EstimatorParams.bias_time`);
- position bias ``dp`` [m, world]: the velocity bias integrated and pulled back by the GNSS position fusion,
  dp' = dv - dp / position_time, so the reported position drifts consistently with the reported velocity and
  stays bounded (steady state dp = position_time * dv);
- attitude bias ``dth`` [rad, a small rotation about the world axes]: Gauss-Markov like ``dv`` (tilt only: the
  heading error does not enter the position loop's balance);
- noise: the IMU noise that passes the EKF's output predictor (time constant ``noise_time``) on velocity and
  attitude, and the gyro noise after PX4's gyro low-pass on the body rates.

The reported state is ``p + dp``, ``v + dv + nv``, ``exp(dth + nth) (x) q`` and ``w + nw``. The pure part
(:func:`initial_errors`, :func:`step_errors`, :func:`apply_errors`) takes its normal draws as arguments;
:class:`Estimator` is the seeded shell that draws them. Frames are the paper's: world x north, y west, z up;
body x forward, y left, z up; q Hamilton (w, x, y, z) body -> world.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sitl.dynamics import State

__all__ = [
    "ESTIMATORS",
    "N_DRAWS",
    "PX4_SIH",
    "Estimator",
    "EstimatorErrors",
    "EstimatorParams",
    "apply_errors",
    "estimator_params",
    "initial_errors",
    "step_errors",
]

Vec3 = tuple[float, float, float]
N_DRAWS = 15
"""Standard normal draws per step: dv, dth, nv, nth, nw (3 each, in that order)."""
_BLOCK = 4096
"""Steps of draws taken from the generator at once (one numpy call per 4096 physics steps)."""


@dataclass(frozen=True)
class EstimatorParams:
    """The sizes of the estimator's errors (defaults: PX4's EKF2 on SIH quad-x, see docs/sitl.md)."""

    velocity_bias_sd: Vec3 = (0.20, 0.20, 0.05)
    """[m/s] standard deviation of the velocity bias per world axis (x, y: from SIH's accelerometer noise 4.9x
    EKF2_ACC_NOISE; z: kept below PX4's land detector threshold LNDMC_Z_VEL_MAX 0.25 m/s)."""
    attitude_bias_sd: Vec3 = (0.013, 0.013, 0.0)
    """[rad] standard deviation of the tilt bias about the world x and y axes (0.75 deg each, about 1 deg of
    tilt); none about z."""
    bias_time: float = 30.0
    """[s] correlation time of the biases: one sign through a whole hold, different from flight to flight."""
    position_time: float = 1.2
    """[s] time constant of the GNSS position fusion that bounds the position bias."""
    velocity_noise_sd: Vec3 = (0.038, 0.038, 0.031)
    """[m/s] standard deviation of the velocity noise (SIH's accelerometer noise through the output predictor)."""
    attitude_noise_sd: Vec3 = (0.0031, 0.0031, 0.0007)
    """[rad] standard deviation of the attitude noise (SIH's gyro noise through the output predictor)."""
    noise_time: float = 0.25
    """[s] correlation time of the velocity and attitude noise (EKF2_TAU_VEL, the output predictor)."""
    rate_noise_sd: Vec3 = (0.099, 0.050, 0.021)
    """[rad/s] standard deviation of the body-rate noise (SIH's gyro noise after PX4's 40 Hz gyro low-pass)."""
    rate_noise_time: float = 0.004
    """[s] correlation time of the rate noise: 1 / (2 pi 40 Hz), IMU_GYRO_CUTOFF."""


PX4_SIH = EstimatorParams()
"""The default: PX4's EKF2 as it errs on SIH quad-x."""
ESTIMATORS = ("px4", "ideal")
"""``--estimator`` choices: ``px4`` (PX4_SIH's errors, the default) or ``ideal`` (the true state)."""


def estimator_params(name: str) -> EstimatorParams | None:
    """The parameters ``--estimator NAME`` names; None for ``ideal`` (the true state is reported)."""
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r} (expected one of {', '.join(ESTIMATORS)})")
    return PX4_SIH if name == "px4" else None


@dataclass(frozen=True)
class EstimatorErrors:
    """The estimator's error state at one instant (see the module docstring)."""

    dv: Vec3 = (0.0, 0.0, 0.0)
    """[m/s] velocity bias, world."""
    dp: Vec3 = (0.0, 0.0, 0.0)
    """[m] position bias, world."""
    dth: Vec3 = (0.0, 0.0, 0.0)
    """[rad] attitude bias, a rotation vector about the world axes."""
    nv: Vec3 = (0.0, 0.0, 0.0)
    """[m/s] velocity noise, world."""
    nth: Vec3 = (0.0, 0.0, 0.0)
    """[rad] attitude noise, world."""
    nw: Vec3 = (0.0, 0.0, 0.0)
    """[rad/s] body-rate noise, body."""


def _scaled(sd: Vec3, n: Sequence[float]) -> Vec3:
    return sd[0] * n[0], sd[1] * n[1], sd[2] * n[2]


def initial_errors(params: EstimatorParams, normals: Sequence[float]) -> EstimatorErrors:
    """Errors drawn from the processes' stationary distributions (a flight starts with a bias already there);
    the position bias at its steady state position_time * dv. ``normals``: :data:`N_DRAWS` standard normals."""
    dv = _scaled(params.velocity_bias_sd, normals[0:3])
    tp = params.position_time
    return EstimatorErrors(
        dv=dv,
        dp=(tp * dv[0], tp * dv[1], tp * dv[2]),
        dth=_scaled(params.attitude_bias_sd, normals[3:6]),
        nv=_scaled(params.velocity_noise_sd, normals[6:9]),
        nth=_scaled(params.attitude_noise_sd, normals[9:12]),
        nw=_scaled(params.rate_noise_sd, normals[12:15]),
    )


def _gauss_markov(x: Vec3, sd: Vec3, tau: float, dt: float, n: Sequence[float]) -> Vec3:
    """Exact discretization of x' = -x / tau + white noise, stationary standard deviation sd."""
    a = math.exp(-dt / tau)
    b = math.sqrt(max(0.0, 1.0 - a * a))
    return (a * x[0] + b * sd[0] * n[0], a * x[1] + b * sd[1] * n[1], a * x[2] + b * sd[2] * n[2])


def step_errors(e: EstimatorErrors, params: EstimatorParams, dt: float, normals: Sequence[float]) -> EstimatorErrors:
    """The errors ``dt`` [s] later; ``normals``: :data:`N_DRAWS` standard normals for this step."""
    p = params
    dv = _gauss_markov(e.dv, p.velocity_bias_sd, p.bias_time, dt, normals[0:3])
    a = math.exp(-dt / p.position_time)
    c = p.position_time * (1.0 - a)  # exact for dv held over the step
    dp = (a * e.dp[0] + c * dv[0], a * e.dp[1] + c * dv[1], a * e.dp[2] + c * dv[2])
    return EstimatorErrors(
        dv=dv,
        dp=dp,
        dth=_gauss_markov(e.dth, p.attitude_bias_sd, p.bias_time, dt, normals[3:6]),
        nv=_gauss_markov(e.nv, p.velocity_noise_sd, p.noise_time, dt, normals[6:9]),
        nth=_gauss_markov(e.nth, p.attitude_noise_sd, p.noise_time, dt, normals[9:12]),
        nw=_gauss_markov(e.nw, p.rate_noise_sd, p.rate_noise_time, dt, normals[12:15]),
    )


def _rotation(r: Vec3) -> tuple[float, float, float, float]:
    """The unit quaternion of rotation vector r [rad]."""
    angle = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if angle < 1e-12:
        return 1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]
    s = math.sin(0.5 * angle) / angle
    return math.cos(0.5 * angle), s * r[0], s * r[1], s * r[2]


def apply_errors(e: EstimatorErrors, truth: State) -> State:
    """The state the estimator reports for the true state ``truth`` (a new State; ``u`` and ``t`` copied)."""
    p, v, q, w = truth.p, truth.v, truth.q, truth.w
    aw, ax, ay, az = _rotation((e.dth[0] + e.nth[0], e.dth[1] + e.nth[1], e.dth[2] + e.nth[2]))
    bw, bx, by, bz = (float(c) for c in q)
    qe = np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])  # fmt: skip
    return State(
        p=np.array([p[0] + e.dp[0], p[1] + e.dp[1], p[2] + e.dp[2]]),
        v=np.array([v[0] + e.dv[0] + e.nv[0], v[1] + e.dv[1] + e.nv[1], v[2] + e.dv[2] + e.nv[2]]),
        q=qe / math.sqrt(float(qe @ qe)),
        w=np.array([w[0] + e.nw[0], w[1] + e.nw[1], w[2] + e.nw[2]]),
        u=truth.u,
        t=truth.t,
    )


class Estimator:
    """The seeded error model, stepped with the physics: ``step(dt)`` then ``estimate(truth)``.

    Its generator is ``numpy.random.default_rng([seed, 3])`` (streams 1 and 2 of the same seed are the wind's
    and the IMU's, sitl.sensors), so the same seed gives the same errors.
    """

    def __init__(self, params: EstimatorParams, seed: int = 0) -> None:
        self.params = params
        self.seed = seed
        self._rng = np.random.default_rng([seed, 3])
        self._draws: list[list[float]] = []
        self.errors = initial_errors(params, self._next())

    def _next(self) -> list[float]:
        if not self._draws:
            self._draws = self._rng.standard_normal((_BLOCK, N_DRAWS)).tolist()
            self._draws.reverse()
        return self._draws.pop()

    def step(self, dt: float) -> None:
        """Advance the errors by ``dt`` [s]."""
        self.errors = step_errors(self.errors, self.params, dt, self._next())

    def estimate(self, truth: State) -> State:
        """The reported state for ``truth`` with the current errors."""
        return apply_errors(self.errors, truth)
