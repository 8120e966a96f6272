"""The experiments in their reduced (--quick) form, run whole: metric keys, the claims, the paper's story, the
figures (after the paper's captions: what each case is, every panel what it shows and in which unit; their
structure, not their pixels), the CLI contract (JSON, MCAP, --plot, exit codes) and a flight through a link against
the same flight in process. Each experiment is run once for the module (``results``, about 15 s for the four):
the figures are drawn from those results by the function ``--plot`` calls.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.harness.figure_checks import assert_readable, legend_texts
from tiltlink.app.experiment import main
from tiltlink.experiments import run_experiment
from tiltlink.experiments.common import Result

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
@pytest.mark.parametrize(
    ("name", "words"),
    [
        ("recovery", ["(a) proposed law (21)", "(b) as (a) without the yaw step", "(c) conventional law (35)",
                      "(a_clip) as (a) with per-rotor clipping"]),
        ("flip", ["(a) proposed law (21) + prioritized allocation", "(b) as (a) without the yaw rotation",
                  "(c) conventional law (35) + per-rotor clipping", "(a_fast)", "(c_fast)", "nominal flip"]),
        ("reorient", ["proposed law (21)", "conventional law (35)", "yaw torque forced to 0"]),
    ],
)  # fmt: skip
def test_experiment_figures_say_what_each_case_is(
    results: dict[str, Result], name: str, words: list[str], figures: list[Any], tmp_path: Path
) -> None:
    pytest.importorskip("matplotlib")
    from tiltlink.experiments.plots import plot

    plot(results[name], str(tmp_path / "f.png"))
    (fig,) = figures
    assert_readable(fig)
    legend = " | ".join(legend_texts(fig))
    for w in words:
        assert w in legend, (w, legend)
    cases = [t.get_text() for t in fig.legends[0].get_texts()] if fig.legends else legend_texts(fig)
    assert all(len(t) > 12 for t in cases), cases  # no bare "a", "b_fast"
    yaw = [ax for ax in fig.axes if "yaw error" in ax.get_ylabel()]
    assert yaw, "the yaw-error panel has a y label"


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


@pytest.mark.e2e
def test_cli_json_records_mcap_plots_and_exit_codes(tmp_path: Path, capsys: Any, figures: list[Any]) -> None:
    pytest.importorskip("matplotlib")
    png = tmp_path / "recovery.png"
    rc = main(["recovery", "--quick", "--json", "--record", str(tmp_path), "--plot", str(png)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert png.stat().st_size > 10_000 and len(figures) == 1  # --plot drew the one figure and saved it
    assert set(out) == {"cases", "claims"} and out["cases"]["b"]["max_abs_dx_vs_a_m"] < 0.01
    assert all(c["pass"] for c in out["claims"])
    from mcap.reader import make_reader

    path = tmp_path / "recovery-a.mcap"
    with path.open("rb") as fh:
        stats = make_reader(fh).get_summary().statistics
    assert stats is not None and stats.message_count > 1000
    assert main(["reorient", "--through", "mavlink"]) == 2  # saturation off cannot be flown through rotors
    assert "saturation off" in capsys.readouterr().err


@pytest.mark.e2e
@pytest.mark.parametrize("link", ["mavlink", "zenoh", "xrce"])
def test_through_a_link_matches_in_process(link: str) -> None:
    """One short case through the bridge and the SITL (lockstep, 250 Hz) against the in-process loop: over MAVLink
    the simulator role, over Zenoh and uXRCE-DDS the autopilot role with PX4's bridge (actuator_motors)."""
    from tiltlink.control.controller import ControllerOptions
    from tiltlink.control.scenarios import Step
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
