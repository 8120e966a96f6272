"""End to end: the safety gate's level hold in ``--output rates`` (tiltlink.experiments.faulty_flight: the UDP
fault proxy between ``tiltlink run --realtime`` and ``python -m sitl autopilot``, free ports, both stopped by PID).

Telemetry blacks out (both ways) 0.5 s into the hover and stays out: the bridge holds for its grace (0.2 s) and
stops, the SITL's offboard-loss failsafe starts after COM_OF_LOSS_T (1 s) and returns the vehicle to its start
point, which is right below the hover. The held set point is a level attitude at the last heading near hover
thrust (SET_ATTITUDE_TARGET, body rates ignored), not the last body rates, so over the hold, the failsafe delay and
the return the vehicle's true position (the SITL's ``--truth-log``, with its PX4-like estimator errors on) stays
within 1.5 m of the start point horizontally.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sitl.truth_log import read_truth_log
from tiltlink.experiments.faulty_flight import faulty_flight

pytestmark = pytest.mark.e2e


def test_a_blackout_in_rates_output_holds_a_level_attitude_and_the_vehicle_stays_put(tmp_path: Path) -> None:
    truth = tmp_path / "truth.csv"
    r = faulty_flight(blackout=(2.5, 8.0), hover=2.5, sitl_args=["--truth-log", str(truth)])
    log = "\n".join(r.stderr)
    assert r.code == 6 and "holding a level attitude" in log, (r.code, log)
    assert r.proxy["down"]["blacked_out"] > 0, r.proxy  # the blackout did happen
    tr = read_truth_log(truth)
    off = np.hypot(tr.p[:, 0] - tr.p[0, 0], tr.p[:, 1] - tr.p[0, 1])
    assert tr.p[:, 2].max() > 0.5, "it flew"
    assert off.max() < 1.5, f"{off.max():.2f} m off at t = {tr.t[off.argmax()]:.2f} s"
