"""The SITL's PX4-like estimator (sitl.estimator) and where the autopilot role reads it: its errors' sizes and
correlation, seeding, the position bias bound, ideal = truth, and that telemetry and PX4's controllers see the
estimate while the plant and the truth log keep the truth."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sitl.autopilot.config import load_vehicle_with_autopilot
from sitl.autopilot.core import AutopilotCore
from sitl.dynamics import State
from sitl.estimator import (
    N_DRAWS,
    PX4_SIH,
    Estimator,
    EstimatorErrors,
    EstimatorParams,
    apply_errors,
    estimator_params,
    step_errors,
)
from sitl.truth_log import COLUMNS, TruthLog, read_truth_log
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

SIH = ROOT / "configs" / "sih_quadx.toml"
DT = 0.001


def _hover_truth() -> State:
    return State(p=np.array([1.0, -2.0, 1.5]), v=np.zeros(3), q=np.array([1.0, 0.0, 0.0, 0.0]), w=np.zeros(3))


def _series(est: Estimator, seconds: float, dt: float = 0.01) -> list[EstimatorErrors]:
    out = []
    for _ in range(round(seconds / dt)):
        est.step(dt)
        out.append(est.errors)
    return out


def test_same_seed_same_errors_other_seed_other_errors() -> None:
    a, b, c = Estimator(PX4_SIH, 7), Estimator(PX4_SIH, 7), Estimator(PX4_SIH, 8)
    for _ in range(500):
        a.step(DT), b.step(DT), c.step(DT)
    assert a.errors == b.errors
    assert a.errors.dv != c.errors.dv


def test_velocity_and_tilt_bias_have_px4s_size_over_many_flights() -> None:
    """Across seeds (flights), the velocity bias has its standard deviation per axis and the tilt is about 1 deg."""
    errors = [Estimator(PX4_SIH, s).errors for s in range(400)]  # one estimator per seed (about 30 ms each)
    dv = np.array([e.dv for e in errors])
    tilt = np.array([e.dth for e in errors])
    assert np.std(dv[:, 0]) == pytest.approx(0.20, rel=0.15)
    assert np.std(dv[:, 2]) == pytest.approx(0.05, rel=0.15)
    tilt_deg = np.degrees(np.hypot(tilt[:, 0], tilt[:, 1]))
    assert 0.7 < np.median(tilt_deg) < 1.2
    assert np.all(tilt[:, 2] == 0.0)  # no heading bias


def test_bias_is_slow_noise_is_fast() -> None:
    """Over an 8 s hold the velocity bias changes by sd sqrt(2 (1 - exp(-8 / 30))) = 0.14 m/s rms (it keeps its
    size and mostly its sign); the velocity noise decorrelates within a second."""
    changes = []
    for seed in range(60):
        est = Estimator(PX4_SIH, seed)
        start = est.errors.dv[0]
        run = _series(est, 8.0, dt=0.05)
        changes.append(run[-1].dv[0] - start)
    expected = 0.20 * math.sqrt(2.0 * (1.0 - math.exp(-8.0 / PX4_SIH.bias_time)))
    assert float(np.sqrt(np.mean(np.square(changes)))) == pytest.approx(expected, rel=0.3)
    nv = np.array([e.nv[0] for e in _series(Estimator(PX4_SIH, 3), 60.0)])
    lag = 100  # 1 s at dt 0.01
    assert abs(np.corrcoef(nv[:-lag], nv[lag:])[0, 1]) < 0.2


def test_position_bias_follows_the_velocity_bias_and_stays_bounded() -> None:
    """dp' = dv - dp / tau_p: with a held velocity bias the position bias settles at tau_p dv, not a ramp."""
    p = EstimatorParams(velocity_bias_sd=(0.0, 0.0, 0.0), attitude_bias_sd=(0.0, 0.0, 0.0),
                        velocity_noise_sd=(0.0, 0.0, 0.0), attitude_noise_sd=(0.0, 0.0, 0.0),
                        rate_noise_sd=(0.0, 0.0, 0.0), bias_time=1e12)  # fmt: skip
    e = EstimatorErrors(dv=(0.25, -0.1, 0.0))
    zeros = [0.0] * N_DRAWS
    for _ in range(round(10.0 / DT)):
        e = step_errors(e, p, DT, zeros)
    assert e.dv == pytest.approx((0.25, -0.1, 0.0))
    assert e.dp[0] == pytest.approx(p.position_time * 0.25, rel=1e-3)
    assert e.dp[1] == pytest.approx(p.position_time * -0.1, rel=1e-3)


def test_reported_state_is_truth_plus_errors() -> None:
    e = EstimatorErrors(dv=(0.22, 0.0, 0.0), dp=(0.3, 0.0, 0.0), dth=(0.0, math.radians(0.95), 0.0))
    truth = _hover_truth()
    est = apply_errors(e, truth)
    assert est.p == pytest.approx(truth.p + np.array([0.3, 0.0, 0.0]))
    assert est.v == pytest.approx([0.22, 0.0, 0.0])
    # the reported thrust axis is 0.95 deg off the true one
    w, x, y, z = est.q
    body_z = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    assert math.degrees(math.acos(body_z[2])) == pytest.approx(0.95, abs=1e-6)
    assert np.linalg.norm(est.q) == pytest.approx(1.0)


def test_ideal_is_no_estimator() -> None:
    assert estimator_params("ideal") is None
    assert estimator_params("px4") is PX4_SIH
    with pytest.raises(ValueError, match="unknown estimator"):
        estimator_params("ekf3")


class _Sink:
    def __init__(self) -> None:
        self.out: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.out.append(bytes(buf))


def _core(estimator: EstimatorParams | None, seed: int = 0) -> tuple[AutopilotCore, _Sink]:
    params, ap = load_vehicle_with_autopilot(SIH)
    sink = _Sink()
    core = AutopilotCore(params, mavlink.MAVLink(sink, 1, 1), "px4-1.14", ap)
    core.use_estimator(estimator, seed)
    return core, sink


def _last(sink: _Sink, mtype: str) -> Any:
    rx = mavlink.MAVLink(None)
    msgs = [m for b in sink.out for m in rx.parse_buffer(b) or [] if m.get_type() == mtype]
    assert msgs, mtype
    return msgs[-1]


def test_telemetry_reports_the_estimate_while_the_vehicle_stands_still() -> None:
    """On the ground the vehicle is still; LOCAL_POSITION_NED carries the estimator's velocity bias (NED)."""
    core, sink = _core(PX4_SIH, seed=1)
    core.advance(0.5)
    truth = core.vehicle.state
    assert np.all(truth.v == 0.0)
    lp = _last(sink, "LOCAL_POSITION_NED")
    dv = core.estimator.errors.dv  # type: ignore[union-attr]
    assert lp.vx == pytest.approx(dv[0], abs=0.15)  # plus the velocity noise
    assert math.hypot(lp.vx, lp.vy) > 0.0
    ideal, sink_i = _core(None)
    ideal.advance(0.5)
    lp_i = _last(sink_i, "LOCAL_POSITION_NED")
    assert (lp_i.vx, lp_i.vy, lp_i.vz) == (0.0, 0.0, 0.0)


def test_truth_log_keeps_truth_and_estimate(tmp_path: Path) -> None:
    core, _ = _core(PX4_SIH, seed=2)
    path = tmp_path / "truth.csv"
    core.truth_log = TruthLog.open(path, rate_hz=50.0)
    core.advance(1.0)
    core.truth_log.close()
    with open(path) as f:
        assert f.readline().strip().split(",") == list(COLUMNS)
    tr = read_truth_log(path)
    assert len(tr.t) == pytest.approx(50, abs=1)
    assert np.allclose(tr.p, 0.0) and np.allclose(tr.v, 0.0)  # the vehicle on the ground
    assert np.all(np.abs(tr.est_v[:, 0] - tr.v[:, 0]) > 0.0)  # the estimate beside it differs
    assert np.allclose(np.linalg.norm(tr.est_q, axis=1), 1.0, atol=1e-5)


def test_truth_log_rejects_a_bad_rate() -> None:
    with pytest.raises(ValueError, match="rate"):
        TruthLog(io.StringIO(), rate_hz=0.0)
