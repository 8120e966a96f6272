"""The attitude laws in closed loop (Fig. 4): the reduced attitude converges faster with the tilt law, and the
exact option decouples it from the yaw torque."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.harness.attitude_sim import CFG, simulate_attitude
from tiltlink.control.laws import conventional, tilt_prioritized
from tiltlink.control.scenarios import FIG4_ERROR

G, J = CFG.attitude, CFG.inertia


@pytest.mark.e2e
def test_fig4_reduced_attitude_converges_faster_with_the_tilt_law():
    tilt = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=1.5)
    conv = simulate_attitude(conventional, FIG4_ERROR, T=1.5)

    def settle(series, deg):
        above = np.nonzero(series > math.radians(deg))[0]
        return (above[-1] + 1) * 5e-4 if len(above) else 0.0

    assert tilt[-1, 1] < math.radians(0.01)  # the reduced attitude error converges
    assert settle(tilt[:, 1], 5.0) < settle(conv[:, 1], 5.0)  # ... faster (Fig. 4)
    assert settle(tilt[:, 2], 5.0) > settle(conv[:, 2], 5.0)  # ... at the cost of a slower yaw


@pytest.mark.e2e
def test_exact_option_decouples_the_reduced_attitude_from_the_yaw_torque():
    """Fig. 5 / erratum 5: with τz = 0 the printed law moves φ_red slightly; the exact option not at all."""
    ref = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6)
    tz0 = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6, tz0=True)
    printed = np.max(np.abs(ref[:, 1] - tz0[:, 1]))
    ref_x = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6, exact=True)
    tz0_x = simulate_attitude(tilt_prioritized, FIG4_ERROR, T=0.6, exact=True, tz0=True)
    exact = np.max(np.abs(ref_x[:, 1] - tz0_x[:, 1]))
    conv = np.max(
        np.abs(
            simulate_attitude(conventional, FIG4_ERROR, T=0.6)[:, 1]
            - simulate_attitude(conventional, FIG4_ERROR, T=0.6, tz0=True)[:, 1]
        )
    )
    assert math.degrees(printed) < 0.2  # about 0.02° (paper-notes)
    assert math.degrees(exact) < 1e-6
    assert math.degrees(conv) > 2.0  # about 5° for the conventional law
