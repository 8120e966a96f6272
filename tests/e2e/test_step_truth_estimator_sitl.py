"""End to end: the 2 m / 135 deg step through the SITL's autopilot role with its PX4-like estimator on (the
default), judged on the TRUE trajectory from the SITL's truth log, not on the estimate the bridge flew on.

With the paper's PD position loop (48) alone, the estimator's velocity bias and tilt error are balanced by a
steady position error (kp e = kd dv + g dtheta): the vehicle holds off the target, as it did on PX4 with SIH
(0.35 m there). This test shows that offset; with integral action in the position loop the same flight is to
settle on the target.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.harness.estimator_flight import STEP_DX, fly_step

pytestmark = pytest.mark.e2e  # a SITL subprocess and a closed-loop flight through the bridge


def test_pd_position_loop_holds_off_the_target_in_truth(tmp_path: Path) -> None:
    flight = fly_step(tmp_path, output="rates", estimator="px4", seed=0)
    t, rel = flight.true_step()
    tr = flight.truth
    hold = (tr.t > flight.t_hold_end - 2.0) & (tr.t <= flight.t_hold_end)
    # in the hold the estimator reported a velocity the vehicle did not have
    assert np.mean(np.hypot(*(tr.est_v[hold, :2] - tr.v[hold, :2]).T)) > 0.1
    # it did fly the step (most of it) ...
    assert np.max(rel[:, 0]) > 0.8 * STEP_DX
    # ... and, in truth, ends away from the target: the offset the issue describes
    last = t >= t[-1] - 0.5
    offset = np.mean(rel[last, :2], axis=0) - (STEP_DX, 0.0)
    assert float(np.hypot(*offset)) > 0.1, offset
