"""The figures the CLI draws are readable: every panel says what it shows and in which unit, legends say in
words what each case is (after the paper's captions), references are drawn over the measured lines. Only the
figures' structure is checked (labels, legends, line styles), not their pixels."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.harness.figure_checks import assert_readable, legend_texts
from tiltlink.app.experiment import main as experiment
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.recorder import Recorder
from tiltlink.review.report import main as review

pytest.importorskip("matplotlib")


def test_sweep_figure_names_the_cases(figures: list[Any], tmp_path: Path) -> None:
    experiment(["sweep", "--quick", "-n", "40", "--horizon", "3", "-q", "--plot", str(tmp_path / "s.png")])
    (fig,) = figures
    assert_readable(fig)
    legend = " | ".join(legend_texts(fig))
    assert "proposed law + prioritized allocation" in legend and "% converged" in legend


def test_review_figure_reference_over_the_vehicle_and_labels(figures: list[Any], tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with Recorder(path, demo_metadata()) as rec:
        demo_flight(rec, cycles=1500)
    assert review([str(path), "--plot", str(tmp_path / "r.png")]) == 0
    (fig,) = figures
    assert_readable(fig)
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
