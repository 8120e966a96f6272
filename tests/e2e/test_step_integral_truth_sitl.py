"""End to end (issue 25): the 2 m / 135 deg step through the SITL's autopilot role on PX4's erring estimate (the
default), with the position integral on (``tiltlink run``'s default) and off (the paper's PD loop (48)), judged
on the TRUE trajectory from the SITL's truth log.

The target the controller can reach in truth is the set point moved by the estimator's own position drift since
arming (``est_p - p`` in the truth log, a GNSS-like error no controller flying on the estimate can see): seed 0
drifts 0.23 m in y over the flight, so even with the integral the raw true error at the end is 0.22 m.
Each flight is therefore judged on ``true position + drift since arming - set point`` (the raw true error is
that minus the drift; a failure message shows both). Torque-thrust output, so the yaw is the bridge's law: in rates the
autopilot's yaw-rate loop overshoots by 31-35 deg (docs/px4.md), which is not this test's subject.

Measured (seeds 0, 1, 2; lockstep, so the same flight every time within a few ms and mm), with the integral
(and the position loop's drag feed-forward, ``[position] linear_drag``: the SIH quad-x's 1 N/(m/s) of drag,
unmodelled, adds c/m to (48)'s damping and took this rise to 3.6-3.7 s): 95 % of the step reached after 2.43,
2.26, 2.29 s, an overshoot of 0.061, 0.021, 0.047 m, |y| at most 0.062-0.065 m, max tilt 24.6-27.3 deg, the
hold ending 0.007, 0.031, 0.046 m off that target (raw true error 0.23, 0.13, 0.23 m), and the yaw within 5 deg
from 1.38 s on (at most 2.6 deg off after 1.5 s). Without the integral the hold ends 0.113, 0.095, 0.29 m off.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.harness.estimator_flight import STEP_DX, YAW_DEG, StepFlight, fly_step

pytestmark = pytest.mark.e2e  # a SITL subprocess and a closed-loop flight through the bridge


def _reachable_error(flight: StepFlight) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times from the step [s], true position + the estimator's drift since arming - the set point [m],
    the estimator's drift since arming [m]) over the step scenario; the set point is the true position at
    arming plus the step (the mission's frame starts where the vehicle stood)."""
    tr = flight.truth
    i_arm = int(np.searchsorted(tr.t, flight.t_arm))
    drift = (tr.est_p - tr.p) - (tr.est_p[i_arm] - tr.p[i_arm])
    target = tr.p[i_arm] + (STEP_DX, 0.0, 0.0)
    sel = (tr.t >= flight.t_step) & (tr.t <= flight.t_hold_end)
    return tr.t[sel] - flight.t_step, tr.p[sel] + drift[sel] - target, drift[sel]


@pytest.mark.parametrize("integral", [True, False], ids=["integral", "pd"])
def test_the_step_settles_on_the_target_only_with_the_integral(tmp_path: Path, integral: bool) -> None:
    flight = fly_step(tmp_path, output="torque-thrust", estimator="px4", seed=0, position_integral=integral)
    t, err, drift = _reachable_error(flight)
    last = t >= t[-1] - 0.5
    offset = float(np.hypot(*np.mean(err[last, :2], axis=0)))
    raw = float(np.hypot(*np.mean(err[last, :2] - drift[last, :2], axis=0)))  # true position - set point
    why = {"offset": offset, "raw_true_error": raw, "drift": drift[-1, :2].tolist()}
    assert np.max(err[:, 0] + STEP_DX) > 0.8 * STEP_DX  # it flew the step
    ty, yaw = flight.true_yaw_deg()
    assert np.all(np.abs(yaw[ty >= 1.5] - YAW_DEG) < 5.0)  # yaw within 5 deg by 1.5 s and staying there
    if not integral:
        assert offset > 0.1, why  # (48) alone holds off the target: the offset of issue 25 (0.113 m)
        return
    assert offset < 0.05, why  # settled on the target in the hold
    assert np.max(np.abs(err[:, 1])) <= 0.10
    x0 = err[0, 0]
    reached = (err[:, 0] - x0) >= 0.95 * -x0
    assert reached.any() and t[np.argmax(reached)] < 3.0, t[np.argmax(reached)]  # 95 % within 3 s (2.43 s)
