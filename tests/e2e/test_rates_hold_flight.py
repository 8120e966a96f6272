"""End to end: the safety gate's level hold in ``--output rates`` (tiltlink.experiments.faulty_flight: the UDP
fault proxy between ``tiltlink run --realtime`` and ``python -m sitl autopilot``, free ports, both stopped by PID).

The telemetry is lost (autopilot -> bridge only: set points still arrive) 0.3 s into the 2 m / 135 deg step,
while the vehicle is tilted and turning. The bridge holds for its grace (0.2 s) and stops streaming; the autopilot
keeps the last set point it got until its offboard-loss failsafe (COM_OF_LOSS_T 1 s, plus 1 s). Held body rates
keep PX4's rate loop turning the vehicle through all of that: measured, it rolled past 120 deg and hit the ground
0.6 s after the loss. The level hold (SET_ATTITUDE_TARGET with a level attitude at the last heading, rates
ignored) lets PX4's attitude loop level it: measured, 10 deg of tilt 0.4 s after the loss, 1.4 m up. The SITL
runs on 1.5 s after the bridge has stopped, and its truth log (``--truth-log``) is judged.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sitl.truth_log import read_truth_log
from tiltlink.experiments.faulty_flight import faulty_flight

pytestmark = pytest.mark.e2e


def test_telemetry_lost_mid_step_in_rates_output_the_level_hold_keeps_the_vehicle_up(tmp_path: Path) -> None:
    truth = tmp_path / "truth.csv"
    r = faulty_flight(blackout=(2.3, 30.0), dark="down", hover=6.0, bridge_args=["--scenario", "step"],
                      sitl_args=["--truth-log", str(truth)], linger=1.5)  # fmt: skip
    log = "\n".join(r.stderr)
    assert r.code == 6 and "holding a level attitude" in log, (r.code, log)
    assert r.proxy["down"]["lost"] > 0 and r.proxy["up"]["blacked_out"] == 0, r.proxy  # telemetry only
    tr = read_truth_log(truth)
    x, y = tr.q[:, 1], tr.q[:, 2]
    tilt = np.degrees(2.0 * np.arcsin(np.clip(np.hypot(x, y), 0.0, 1.0)))
    up = np.flatnonzero(tr.p[:, 2] > 1.0)
    assert up.size, "it flew"
    after = slice(up[0], None)  # from the climb to the end of the log (the bridge gone 1.5 s)
    moved = np.flatnonzero(tr.p[after, 0] - tr.p[0, 0] > 0.05)
    assert moved.size, "the step started"
    assert tr.p[after, 2].min() > 0.8, f"down to {tr.p[after, 2].min():.2f} m"
    assert tilt[after][-int(0.5 / np.median(np.diff(tr.t))) :].max() < 15.0, "level at the end"
    assert tilt[after].max() < 90.0, f"tilted {tilt[after].max():.0f} deg"
