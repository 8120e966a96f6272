"""The figures of each experiment's quick form say what each case is (after the paper's captions), every panel
what it shows and in which unit. Only the figures' structure is checked (labels, legends), not their pixels."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.harness.figure_checks import assert_readable, legend_texts
from tiltlink.app.experiment import main as experiment

pytest.importorskip("matplotlib")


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
    assert_readable(fig)
    legend = " | ".join(legend_texts(fig))
    for w in words:
        assert w in legend, (w, legend)
    cases = [t.get_text() for t in fig.legends[0].get_texts()] if fig.legends else legend_texts(fig)
    assert all(len(t) > 12 for t in cases), cases  # no bare "a", "b_fast"
    yaw = [ax for ax in fig.axes if "yaw error" in ax.get_ylabel()]
    assert yaw, "the yaw-error panel has a y label"
