"""Robustness maps: the --vary grid, the plant of a cell, the map's JSON, Markdown and figure through the CLI."""

from __future__ import annotations

import json

import pytest

from tiltlink.app.experiment import main
from tiltlink.control.config import load_config
from tiltlink.experiments import convergence, robustness, sweep
from tiltlink.experiments.montecarlo import Plant

CFG = load_config("configs/hummingbird.toml")


def test_parse_vary() -> None:
    axes = robustness.parse_vary(["inertia=0.7:1.3:7", "rotors.time_constant=0,0.025", "kappa=1.1"])
    assert axes == {"inertia": [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3], "rotor_lag": [0.0, 0.025], "kappa": [1.1]}
    assert robustness.plant_for({"inertia": 1.2, "inertia_z": 0.5, "rotor_lag": 0.01}) == Plant(
        inertia=(1.2, 1.2, 0.6), rotor_lag=0.01
    )
    for bad, msg in [("mass=1:2:3", "not a plant key"), ("inertia", "expected"), ("inertia=1:2", "LO:HI:N"),
                     ("inertia=0:1:3", "> 0"), ("rotor_lag=-0.1", ">= 0"), ("inertia=1:2:x", "integer"),
                     ("inertia=1,1", "repeated"), ("inertia=1:2:100000", "within")]:  # fmt: skip
        with pytest.raises(ValueError, match=msg):
            robustness.parse_vary([bad])
    with pytest.raises(ValueError, match="twice"):
        robustness.parse_vary(["inertia=1", "vehicle.inertia=2"])


def test_map_cli_json_markdown_and_figure(tmp_path, capsys) -> None:
    args = ["sweep", "--vary", "inertia=1,1.2", "--vary", "rotor_lag=0,0.02", "-n", "12", "--horizon", "4",
            "--cases", "proposed_sat,conventional_sat"]  # fmt: skip
    assert main([*args, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    grid = out["map"]
    assert grid["axes"] == {"inertia": [1.0, 1.2], "rotor_lag": [0.0, 0.02]} and grid["n"] == 12
    assert len(grid["cells"]) == 8 and {c["case"] for c in grid["cells"]} == {"proposed_sat", "conventional_sat"}
    assert all({"converged_fraction", "t_converge_p50_s", "t_converge_p95_s"} <= set(c) for c in grid["cells"])
    assert len(out["claims"]) == 4 and all(c["pass"] for c in out["claims"])  # the ideal cell x 2, Sec. IV-C x 2
    # the ideal cell is the plain sweep's numbers for the same runs
    q0, w0 = convergence.initial_conditions(12, 0, 10.0)
    ideal = next(c for c in grid["cells"] if c["case"] == "proposed_sat" and c["inertia"] == 1 and c["rotor_lag"] == 0)
    plain = convergence.metrics(sweep.simulate("tilt", True, q0, w0, CFG, 4.0))
    assert ideal["t_converge_p95_s"] == plain["t_converge_p95_s"]
    md, png = tmp_path / "map.md", tmp_path / "map.png"
    assert main([*args, "--markdown", str(md), "--plot", str(png)]) == 0
    text = md.read_text()
    assert "**proposed_sat**" in text and "| inertia \\ rotor_lag | 0 | 0.02 |" in text
    assert png.stat().st_size > 10_000
    assert main(["sweep", "--vary", "weight=1", "-n", "4"]) == 2
    assert "not a plant key" in capsys.readouterr().err
    assert main(["sweep", "--cases", "proposed", "-n", "4"]) == 2
    assert main(["sweep", "--workers", "1", "--scheduler", "tcp://127.0.0.1:1", "-n", "4"]) == 2
