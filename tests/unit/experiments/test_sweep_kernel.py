"""The sweep's compiled kernel: bit for bit the NumPy batch path, its plant against the SITL's rigid body, the same
numbers for any chunking or thread count."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sitl.config import load_vehicle
from sitl.dynamics import State, Vehicle
from tiltlink.control import batch as vz
from tiltlink.control.config import load_config
from tiltlink.experiments import montecarlo, sweep
from tiltlink.experiments.montecarlo import Case, Plant

CONFIG = "configs/hummingbird.toml"
CFG = load_config(CONFIG)
PLANTS = {
    "ideal": Plant(),
    "inertia": Plant(inertia=(1.3, 1.3, 0.7)),
    "lag_arm_kappa": Plant(inertia=(0.9, 0.9, 1.2), arm_length=0.9, kappa=1.2, rotor_lag=0.03),
}


def _initial(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Random runs plus the split's special points: q0 = q3 = 0 exactly (singular), subnormal q0, q3 (rescaled
    branch), at rest at the set point (converged at t = 0), upside down at rest."""
    q, w = sweep.initial_conditions(n, 5, 10.0)
    special = np.array([[0.0, 0.6, 0.8, 0.0], [5e-324, 0.0, 1.0, 5e-324], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    return np.concatenate([q, special]), np.concatenate([w, np.zeros((4, 3))])


@pytest.mark.parametrize("plant", ["ideal", "lag_arm_kappa"])
@pytest.mark.parametrize("case", list(sweep.CASES))
def test_kernel_equals_the_numpy_path_bit_for_bit(case: str, plant: str) -> None:
    """Every law and saturation choice on two plants: ideal (unit scales, no rotor lag: lag factors 0) and
    lag_arm_kappa (every plant column off its ideal value). The "inertia" plant (scaled inertia only) is a plant row
    between the two through the same code, so it is not run here (it is in test_plant_matches_the_sitl_rigid_body);
    each case costs about 3 s, in the NumPy path."""
    q0, w0 = _initial(17)  # 21 runs: an odd count exercises the kernel's unpaired last vehicle
    law, sat = sweep.CASES[case]
    ref = sweep.simulate_numpy(law, sat, q0, w0, CFG, 2.5, plant=PLANTS[plant])
    got = sweep.simulate(law, sat, q0, w0, CFG, 2.5, plant=PLANTS[plant])
    assert ref["converged"].sum() >= 10 and np.isfinite(ref["t_converge"]).any()  # not a vacuous comparison
    for key in ref:
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)


def test_the_result_does_not_depend_on_chunks_or_threads() -> None:
    q0, w0 = _initial(40)
    model = montecarlo.make_model(CFG, 0.8, 1e-3, sweep.TOL_DEG)
    cases = {"a": Case("tilt", True), "b": Case("conventional", False, PLANTS["lag_arm_kappa"])}
    whole = montecarlo.run_cases(model, cases, q0, w0, chunk=1000)
    small = montecarlo.run_cases(model, cases, q0, w0, chunk=3)
    for name, case in cases.items():
        serial = montecarlo.run_chunk(model, case, q0, w0, parallel=False)
        for field in montecarlo.Raw._fields:
            np.testing.assert_array_equal(getattr(small[name], field), getattr(whole[name], field))
            np.testing.assert_array_equal(getattr(serial, field), getattr(whole[name], field))
    with pytest.raises(ValueError, match="chunk"):
        montecarlo.run_cases(model, cases, q0, w0, chunk=0)


@pytest.mark.parametrize("plant", ["inertia", "lag_arm_kappa"])
def test_plant_matches_the_sitl_rigid_body(plant: str) -> None:
    """An independent check of the plant model: the SITL's Vehicle (its own RK4, per-rotor lag, mixer from rotor
    positions) with the varied parameters, fed the rotor thrusts u = B⁻¹ v̂ of the same law and allocation."""
    p = PLANTS[plant]
    base = load_vehicle(CONFIG)
    params = dataclasses.replace(
        base,
        inertia=tuple(j * f for j, f in zip(base.inertia, p.inertia, strict=True)),
        positions=tuple((x * p.arm_length, y * p.arm_length) for x, y in base.positions),
        kappa=base.kappa * p.kappa,
        time_constant=p.rotor_lag,
    )
    q0, w0 = sweep.initial_conditions(6, 11, 6.0)
    steps, dt = 300, 1e-3
    got = montecarlo.run_chunk(montecarlo.make_model(CFG, steps * dt, dt, sweep.TOL_DEG), Case("tilt", True, p), q0, w0)
    g = CFG.geometry
    hover = np.full(4, CFG.hover_thrust / 4.0)
    for i in range(len(q0)):
        veh = Vehicle(params, State(p=np.array([0.0, 0.0, 100.0]), q=q0[i], w=w0[i], u=hover))
        for _ in range(steps):
            s = veh.values
            q, w = np.array([s[6:10]]), np.array([s[10:13]])
            tau = vz.tilt_prioritized(q, w, np.array([[1.0, 0.0, 0.0, 0.0]]), CFG.attitude, CFG.inertia)
            f, tau, _ = vz.allocate_plus(np.array([CFG.hover_thrust]), tau, g.arm_length, g.kappa, g.u_min, g.u_max)
            veh.advance(g.unmix((f[0], *tau[0])), dt)
        s = veh.values
        np.testing.assert_allclose(got.q[i], s[6:10], atol=1e-9)
        np.testing.assert_allclose(got.w[i], s[10:13], atol=1e-8)
