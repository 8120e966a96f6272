"""The figures the CLI draws are readable: every panel says what it shows and in which unit, legends say in
words what each case is (after the paper's captions), references are drawn over the measured lines. Only the
figures' structure is checked (labels, legends, line styles), not their pixels."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tiltlink.app.experiment import main as experiment
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.recorder import Recorder
from tiltlink.review.report import main as review

pytest.importorskip("matplotlib")


def _texts(fig: Any) -> list[str]:
    out = [t.get_text() for t in fig.legends[0].get_texts()] if fig.legends else []
    for ax in fig.axes:
        if ax.get_legend() is not None:
            out += [t.get_text() for t in ax.get_legend().get_texts()]
    return out


def _panels(fig: Any) -> list[Any]:
    return [ax for ax in fig.axes if ax.get_lines() or ax.patches or ax.images]  # colour bars excluded


def _readable(fig: Any) -> None:
    assert fig.get_suptitle() or all(ax.get_title() for ax in _panels(fig))
    for ax in _panels(fig):
        assert ax.get_ylabel().strip(), ax.get_title()
        if ax.get_lines() and not ax.images:
            assert "[" in ax.get_ylabel() or "fraction" in ax.get_ylabel() or "runs" in ax.get_ylabel(), ax.get_ylabel()
    bottom = [ax for ax in _panels(fig) if ax.get_xlabel()]
    assert bottom and all("[" in ax.get_xlabel() or "(" in ax.get_xlabel() for ax in bottom)


@pytest.mark.e2e  # runs each experiment's quick form (reorient ~5 s)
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
    name: str, words: list[str], figures: list[Any], tmp_path: Path
) -> None:
    experiment([name, "--quick", "--no-record", "-q", "--plot", str(tmp_path / "f.png")])
    (fig,) = figures
    _readable(fig)
    legend = " | ".join(_texts(fig))
    for w in words:
        assert w in legend, (w, legend)
    cases = [t.get_text() for t in fig.legends[0].get_texts()] if fig.legends else _texts(fig)
    assert all(len(t) > 12 for t in cases), cases  # no bare "a", "b_fast"
    yaw = [ax for ax in fig.axes if "yaw error" in ax.get_ylabel()]
    assert yaw, "the yaw-error panel has a y label"


def test_sweep_figure_names_the_cases(figures: list[Any], tmp_path: Path) -> None:
    experiment(["sweep", "--quick", "-n", "40", "--horizon", "3", "-q", "--plot", str(tmp_path / "s.png")])
    (fig,) = figures
    _readable(fig)
    legend = " | ".join(_texts(fig))
    assert "proposed law + prioritized allocation" in legend and "% converged" in legend


def test_review_figure_reference_over_the_vehicle_and_labels(figures: list[Any], tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path, demo_metadata()) as rec:
        demo_flight(rec, cycles=1500)
    assert review([str(path), "--plot", str(tmp_path / "r.png")]) == 0
    (fig,) = figures
    _readable(fig)
    by_label = {ax.get_ylabel(): ax for ax in fig.axes}
    for wanted in ("τx [N m]", "τy [N m]", "τz [N m]", "yaw error [deg]", "rotor thrust [N]", "motor command [0..1]"):
        assert wanted in by_label, sorted(by_label)
    z_axes = next(ax for label, ax in by_label.items() if label.startswith("z [m]"))
    lines = {line.get_label(): line for line in z_axes.get_lines()}
    z, ref = lines["z"], lines["z reference"]
    assert ref.get_zorder() > z.get_zorder()  # drawn on top
    assert ref.get_linestyle() != "-" and ref.get_color() != z.get_color() and ref.get_linewidth() < z.get_linewidth()
    # the labels of a column share one x position (no label over its neighbour's ticks)
    for col in (0, 1):
        xs = {round(ax.yaxis.label.get_position()[0], 3) for ax in fig.axes[col::2]}
        assert len(xs) == 1, xs
