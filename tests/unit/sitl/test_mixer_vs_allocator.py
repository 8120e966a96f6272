"""PX4's sequential desaturation twice, as tiltlink's baseline allocator
(tiltlink.control.allocation.SequentialDesaturation) and as the SITL's v1.13 mixer (sitl.px4.mixer.Px4Mixer):
the SITL models PX4's behaviour independently, so the two are cross-tested here. Both take their vehicle from
the one vehicle-file parser (tiltlink.wire.vehicle_config).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from sitl.config import VehicleParams, load_vehicle
from sitl.dynamics import mixer_matrix
from sitl.px4.mixer import Px4Mixer
from tests.harness.paths import ROOT
from tiltlink.control.allocation import SequentialDesaturation
from tiltlink.control.config import VehicleConfig, load_config

CONFIGS = sorted((ROOT / "configs").glob("*.toml"))


def _both(path: Path) -> tuple[VehicleParams, VehicleConfig]:
    return load_vehicle(path), load_config(path)


def test_the_plant_and_the_controller_come_from_one_parsed_file() -> None:
    """The SITL's plant and tiltlink's geometry carry the same numbers (the mixer B of eq. (8) included)."""
    for path in CONFIGS:
        sim, cfg = _both(path)
        g = cfg.geometry
        assert (sim.mass, sim.inertia, sim.gravity) == (cfg.mass, cfg.inertia, cfg.gravity)
        assert (sim.positions, sim.spin, sim.u_min, sim.u_max, sim.kappa) == (
            g.positions, g.spin, g.u_min, g.u_max, g.kappa,
        )  # fmt: skip
        np.testing.assert_array_equal(mixer_matrix(sim), np.array(g.B))


# -- PX4's sequential desaturation, twice ----------------------------------------------------------------------
# Units. Px4Mixer takes PX4's normalized group-0 controls c = (roll, pitch, yaw in -1..1, throttle in 0..1) and
# gives relative rotor thrusts r in [0, 1] (FRD); SequentialDesaturation takes the physical demand (f [N],
# tau [N m]) in the paper's frame (FLU) and gives rotor thrusts u in [u_min, u_max] [N]. The mixer's range [0, 1]
# is PX4's output range, idle to full, so it maps to [u_min, u_max]: r = (u - u_min) / (u_max - u_min), and the
# mixer is built with T_max = u_max - u_min. Its wrench_from_controls(c) is then the FRD demand above idle,
# (tau_x, tau_y, tau_z, f - n u_min), which is (tau_x, -tau_y, -tau_z) in FLU. (With u_min = 0, as for SIH quad-x,
# this is exactly how sitl.autopilot applies the mixer's output: T_i = r_i u_max.) Inside that range both mix
# with the same pseudo-inverse directions and shift along the same columns, so the results must agree to
# rounding for every demand, saturating or not.

_EDGES = (-1.0, -0.5, 0.0, 0.5, 1.0)
_THROTTLES = (0.0, 0.25, 0.5, 0.75, 1.0)


def _demands(seed: int, n: int = 2000) -> np.ndarray:
    """Normalized controls: a grid of corners and edges of PX4's control box, then seeded random ones."""
    grid = [(r, p, y, t) for r, p, y, t in itertools.product(_EDGES, _EDGES, _EDGES, _THROTTLES)]
    rng = np.random.default_rng(seed)
    rand = np.column_stack([rng.uniform(-1.0, 1.0, (n, 3)), rng.uniform(0.0, 1.0, n)])
    return np.vstack([np.array(grid), rand])


def _twins(path: Path, airmode: int) -> tuple[Px4Mixer, SequentialDesaturation, float, float]:
    sim, cfg = _both(path)
    g = cfg.geometry
    mixer = Px4Mixer(sim.positions, sim.spin, sim.kappa, g.u_max - g.u_min)
    return mixer, SequentialDesaturation(g, airmode), g.u_min, g.u_max


def _compare(path: Path, airmode: int, controls: np.ndarray) -> tuple[float, np.ndarray | None, int]:
    """(largest rotor-thrust difference [N], the first demand that differs, number of saturating demands)."""
    mixer, px4, u_min, u_max = _twins(path, airmode)
    span = u_max - u_min
    n = mixer.n
    worst, first, saturating = 0.0, None, 0
    for c in controls:
        tx, ty, tz, f_above_idle = mixer.wrench_from_controls(c)
        ours = px4(f_above_idle + n * u_min, tx, -ty, -tz)
        theirs = u_min + span * mixer.mix(c, airmode)
        raw = mixer.matrix @ (c if airmode == 2 else np.array([c[0], c[1], 0.0, c[3]]))
        saturating += bool(np.any(raw < -1e-9) or np.any(raw > 1.0 + 1e-9))
        err = float(np.max(np.abs(np.array(ours.u) - theirs)))
        if err > worst:
            worst = err
            if err > 1e-9 and first is None:
                first = c
    return worst, first, saturating


@pytest.mark.parametrize(
    "airmode",
    [
        0,
        1,
        2,
    ],
)
@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_px4_baseline_agrees_with_the_sitl_mixer(path: Path, airmode: int) -> None:
    controls = _demands(seed=airmode)
    worst, first, saturating = _compare(path, airmode, controls)
    assert saturating > len(controls) // 4  # the comparison covers desaturation, not only the easy interior
    assert worst <= 1e-9, f"rotor thrusts differ by {worst:.3g} N, first at normalized controls {first}"


# MC_AIRMODE 0 on SIH quad-x, roll 0.75 and throttle 0.75 (f = 15 N, tau_x = 0.75 * 2.828 = 2.12 N m), by hand with
# PX4's minimize_saturation: mixed (0.22, 1.28, 1.28, 0.22); reduce-only thrust gain -0.28 -> (-0.06, 1, 1, -0.06);
# the half gain +0.03 is applied -> (-0.03, 1.03, 1.03, -0.03); the roll gain -0.043 -> (0, 1, 1, 0): 10 N of
# thrust and 2 N m of roll. Skipping the half gain gives (0, 0.939, 0.939, 0): 9.39 N and 1.88 N m.
_SIH = ROOT / "configs" / "sih_quadx.toml"
_BY_HAND = np.array([0.0, 1.0, 1.0, 0.0])
_TAU_X = 0.75 * 2 * math.sqrt(2) * 0.2 * 5.0  # one unit of roll = 2 L T_max, L = 0.283 m centre to rotor


def test_sitl_mixer_follows_px4_where_the_twins_part() -> None:
    mixer, _, _, _ = _twins(_SIH, 0)
    c = np.array([0.75, 0.0, 0.0, 0.75])
    tx, ty, tz, f = mixer.wrench_from_controls(c)
    assert (f, tx, ty, tz) == pytest.approx((15.0, _TAU_X, 0.0, 0.0))
    np.testing.assert_allclose(mixer.mix(c, 0), _BY_HAND, atol=1e-12)


def test_px4_baseline_follows_px4_where_the_twins_part() -> None:
    _, px4, _, u_max = _twins(_SIH, 0)
    np.testing.assert_allclose(px4(15.0, _TAU_X, 0.0, 0.0).u, _BY_HAND * u_max, atol=1e-9)
