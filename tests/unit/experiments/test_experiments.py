"""The experiments in their reduced (--quick) form: metric keys, the claims, and the CLI contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tiltlink.control.config import load_config
from tiltlink.control.flip import Flip
from tiltlink.experiments.runner import time_below
from tiltlink.experiments.sweep import initial_conditions


def test_flip_default_is_feasible_near_the_limits_and_the_fast_variant_is_not() -> None:
    cfg = load_config("configs/hummingbird.toml")
    g, jv = cfg.geometry, np.array(cfg.inertia)

    def margin(flip: Flip) -> float:
        t_start = flip.t0 + flip.t_up
        m = math.inf
        for i in range(int(flip.t_rot / 1e-3)):
            r = flip.reference(t_start + i * 1e-3)
            w = np.array(r.w_d)
            tau = jv * np.array(r.dw_d) + np.cross(w, jv * w)  # (12) solved for τ
            u = g.unmix((r.f, *tau))
            m = min(m, min(u) - g.u_min, g.u_max - max(u))
        return m

    assert 0.0 <= margin(Flip()) < 0.15
    assert margin(Flip(t_rot=0.45, f_rot=4.5, yaw_t0=None)) < 0.0


def test_time_below() -> None:
    t = np.arange(5) * 0.1
    assert time_below(t, np.array([9.0, 6.0, 4.0, 6.0, 1.0]), 5.0) == pytest.approx(0.4)
    assert time_below(t, np.zeros(5), 5.0) == 0.0
    assert math.isinf(time_below(t, np.array([0.0, 0, 0, 0, 9.0]), 5.0))


def test_sweep_initial_conditions_are_seeded_and_in_range() -> None:
    q, w = initial_conditions(500, 3, 10.0)
    q2, w2 = initial_conditions(500, 3, 10.0)
    np.testing.assert_array_equal(q, q2)
    np.testing.assert_array_equal(w, w2)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.linalg.norm(w, axis=1).max() <= 10.0
    assert not np.array_equal(q, initial_conditions(500, 4, 10.0)[0])


def test_trace_from_log_keeps_the_scenario_phase_only() -> None:
    from tiltlink.experiments.through_link import MemoryRecorder, trace_from_log

    rec = MemoryRecorder()
    for i, phase in enumerate(("settle", "scenario", "scenario", "return")):
        t = 1.0 + 0.1 * i
        rec.log("/tiltlink/state", 0, {"t": t, "p": [i, 0, 1], "v": [0, 0, 0], "q": [1, 0, 0, 0], "w": [0, 0, 0]})
        rec.log("/tiltlink/reference", 0, {"t": t, "phase": phase, "p": [2, 0, 1], "q_d": [1, 0, 0, 0],
                                           "w_d": [0, 0, 0]})  # fmt: skip
        rec.log("/tiltlink/errors", 0, {"t": t, "red_deg": 90.0, "yaw_deg": 0.0})
        ctl = {"t": t, "v_des": [5, 0, 0, 0], "v_applied": [5, 0, 0, 0], "u": [1] * 4}
        ctl.update(tilt_limited=False, thrust_limited=False, yaw_limited=i == 2)
        rec.log("/tiltlink/control", 0, ctl)
        rec.log("/tiltlink/timing", 0, {"t": t})  # not kept
    tr = trace_from_log("x", rec, 1.1, {})
    np.testing.assert_allclose(tr.t, [0.0, 0.1])
    np.testing.assert_array_equal(tr.p[:, 0], [1, 2])
    assert tr.red_err[0] == pytest.approx(math.pi / 2) and tr.flags[:, 2].tolist() == [False, True]
