"""The experiments in their reduced (--quick) form: metric keys, the claims, and the CLI contract."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tiltlink.app.experiment import main
from tiltlink.control.config import load_config
from tiltlink.control.reference import Flip
from tiltlink.experiments import run_experiment
from tiltlink.experiments.common import Result
from tiltlink.experiments.runner import time_below
from tiltlink.experiments.sweep import initial_conditions

METRICS = {
    "reorient": {
        "proposed": {"t_red_below_5deg_s", "t_red_below_1deg_s", "t_yaw_below_5deg_s", "t_yaw_below_1deg_s",
                     "final_yaw_err_deg", "max_dphi_red_vs_tz0_deg"},
        "conventional": {"max_dphi_red_vs_tz0_deg"},
        "proposed_tz0": {"t_red_below_5deg_s"},
        "conventional_tz0": {"t_red_below_5deg_s"},
    },
    "recovery": {
        "a": {"max_abs_y_m", "t_settle_x_5cm_s", "t_yaw_below_5deg_s"},
        "b": {"max_abs_dx_vs_a_m"},
        "c": {"max_abs_y_m"},
        "a_clip": {"max_abs_y_m"},
    },
    "flip": {k: {"max_pos_err_m", "rms_pos_err_m", "max_red_err_deg"} for k in ("a", "b", "c")},
    "sweep": {k: {"converged_fraction", "t_converge_p50_s", "t_converge_p95_s"}
              for k in ("proposed", "conventional", "proposed_sat", "conventional_sat")},
}  # fmt: skip


@pytest.fixture(scope="module")
def results() -> dict[str, Result]:
    return {name: run_experiment(name, quick=True, progress=False) for name in METRICS}


@pytest.mark.e2e
@pytest.mark.parametrize("name", list(METRICS))
def test_quick_form_has_the_metric_keys_and_every_claim_passes(results: dict[str, Result], name: str) -> None:
    r = results[name]
    for case, keys in METRICS[name].items():
        assert keys <= set(r.cases[case]), (case, keys - set(r.cases[case]))
    assert r.claims and all(set(c) == {"claim", "value", "pass"} for c in r.claims)
    failed = [c["claim"] for c in r.claims if not c["pass"]]
    assert not failed, failed
    json.dumps(r.as_json(), allow_nan=False)  # JSON-safe (inf -> null)


@pytest.mark.e2e
def test_reorient_numbers_tell_the_papers_story(results: dict[str, Result]) -> None:
    c = results["reorient"].cases
    assert c["proposed"]["t_red_below_5deg_s"] < c["conventional"]["t_red_below_5deg_s"]
    assert c["proposed"]["t_yaw_below_5deg_s"] > c["conventional"]["t_yaw_below_5deg_s"]
    # Fig. 5: printed law ~0.014 deg, exact option ~0.001 deg (ZOH), conventional ~5 deg
    assert c["proposed_exact"]["max_dphi_red_vs_tz0_deg"] < c["proposed"]["max_dphi_red_vs_tz0_deg"] < 0.05
    assert c["conventional"]["max_dphi_red_vs_tz0_deg"] > 100 * c["proposed"]["max_dphi_red_vs_tz0_deg"]
    assert math.isinf(c["proposed_tz0"]["t_yaw_below_5deg_s"])  # no yaw torque: the yaw error stays
    assert c["proposed"]["final_yaw_err_deg"] < 1.0


@pytest.mark.e2e
def test_recovery_leaves_the_xz_plane_only_with_the_conventional_law(results: dict[str, Result]) -> None:
    c = results["recovery"].cases
    assert c["a"]["max_abs_y_m"] < 0.02 < 0.1 < c["c"]["max_abs_y_m"]
    assert c["b"]["max_abs_dx_vs_a_m"] < 0.01
    assert c["a"]["yaw_limited_s"] > c["a"]["tilt_limited_s"] > 0.0
    # per-rotor clipping gives up thrust too: the altitude suffers far more than with the prioritized allocation
    assert c["a_clip"]["max_abs_z_err_m"] > 10 * c["a"]["max_abs_z_err_m"]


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


@pytest.mark.e2e
def test_cli_json_records_mcap_and_exit_codes(tmp_path, capsys) -> None:
    rc = main(["recovery", "--quick", "--json", "--record", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert set(out) == {"cases", "claims"} and out["cases"]["b"]["max_abs_dx_vs_a_m"] < 0.01
    assert all(c["pass"] for c in out["claims"])
    from mcap.reader import make_reader

    path = tmp_path / "recovery-a.mcap"
    with path.open("rb") as fh:
        stats = make_reader(fh).get_summary().statistics
    assert stats is not None and stats.message_count > 1000
    assert main(["reorient", "--through", "mavlink"]) == 2  # saturation off cannot be flown through rotors
    assert "saturation off" in capsys.readouterr().err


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


@pytest.mark.e2e
@pytest.mark.parametrize("link", ["mavlink", "zenoh"])
def test_through_a_link_matches_in_process(link: str) -> None:
    """One short case through the bridge and the SITL (lockstep, 250 Hz) against the in-process loop: over MAVLink
    the simulator role, over Zenoh the autopilot role with PX4's Zenoh bridge (actuator_motors)."""
    from tiltlink.control.controller import ControllerOptions
    from tiltlink.control.reference import Step
    from tiltlink.experiments.common import DEFAULT_CONFIG, load
    from tiltlink.experiments.runner import run_vehicle
    from tiltlink.experiments.through_link import run_vehicle_through

    cfg, params = load()
    sc = Step(dx=1.0, yaw_deg=90.0, duration=1.5)
    mav = run_vehicle_through(link, "a", cfg, ControllerOptions(), sc, DEFAULT_CONFIG, rate=250.0)
    proc = run_vehicle("a", cfg, params, ControllerOptions(), sc.reference, sc.duration, sc.start, dt=1 / 250)
    assert len(mav.t) > 300 and abs(mav.t[0] - proc.t[0]) < 0.01
    t = proc.t[(proc.t >= mav.t[0]) & (proc.t <= mav.t[-1])]  # one time grid: a link's run can start a step apart
    for axis in range(3):
        got = np.interp(t, mav.t, mav.p[:, axis])
        want = np.interp(t, proc.t, proc.p[:, axis])
        assert np.abs(got - want).max() < 0.03, axis  # 1.1 cm MAVLink telemetry resolution, takeoff leftovers
    assert np.degrees(np.abs(np.interp(t, mav.t, mav.yaw_err) - np.interp(t, proc.t, proc.yaw_err))).max() < 2.0
    assert 0.8 < mav.p[-1, 0] == pytest.approx(proc.p[-1, 0], abs=0.03)  # the step is flown
