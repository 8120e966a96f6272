"""The SITL's batched rigid body (sitl.batch) equals the single vehicle, and falls, hovers and meets the ground
the same way."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sitl.batch import BatchState, VehicleBatch
from sitl.config import VehicleParams
from sitl.dynamics import State, Vehicle
from tests.harness.sitl_vehicles import hover_thrusts


# -- batch form ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["hb", "sih"])
def test_batch_matches_single_vehicle(name: str, request: pytest.FixtureRequest) -> None:
    p0 = request.getfixturevalue(name)
    rng = np.random.default_rng(5)
    params = [dataclasses.replace(p0, mass=p0.mass * (1 + 0.2 * rng.uniform(-1, 1))) for _ in range(6)]
    n = len(params)
    st0 = BatchState.hover_at(n, 4, 5.0)
    st0.v = rng.normal(size=(n, 3))
    st0.w = rng.normal(size=(n, 3))
    q = rng.normal(size=(n, 4))
    st0.q = q / np.linalg.norm(q, axis=1)[:, None]
    st0.p[0, 2] = 0.0  # one on the ground
    batch = VehicleBatch(params, state=st0)
    singles = [Vehicle(params[i], State(st0.p[i], st0.v[i], st0.q[i], st0.w[i], st0.u[i])) for i in range(n)]
    for _ in range(400):
        u = rng.uniform(0.0, 1.1 * p0.u_max, (n, 4))
        batch.advance(u, 0.002)
        for i, v in enumerate(singles):
            v.advance(u[i], 0.002)
    bs = batch.state
    for i, v in enumerate(singles):
        s = v.state
        np.testing.assert_allclose(bs.p[i], s.p, atol=1e-9)
        np.testing.assert_allclose(bs.q[i], s.q, atol=1e-9)
        np.testing.assert_allclose(bs.w[i], s.w, atol=1e-9)
        np.testing.assert_allclose(bs.u[i], s.u, atol=1e-12)
        assert bs.landed[i] == v.landed
    acc, gyr = batch.imu()
    for i, v in enumerate(singles):
        a1, g1 = v.imu()
        np.testing.assert_allclose(acc[i], a1, atol=1e-9)
        np.testing.assert_allclose(gyr[i], g1, atol=1e-9)


def test_batch_free_fall_hover_and_ground(hb: VehicleParams) -> None:
    n = 3
    st0 = BatchState.hover_at(n, 4, 10.0)
    st0.p[2, 2] = 0.0
    batch = VehicleBatch(hb, n, state=st0)
    u_hover = hover_thrusts(Vehicle(hb))
    cmds = np.stack([np.zeros(4), u_hover, u_hover])
    st1 = batch.step(cmds, 1.0)
    assert st1.p[0, 2] == pytest.approx(10.0 - 0.5 * hb.gravity, abs=1e-9)  # falling
    assert st1.p[1, 2] == pytest.approx(10.0, abs=1e-9)  # hovering
    assert st1.p[2, 2] == 0.0 and st1.landed[2]  # weight exactly balanced on the ground: stays
    st2 = batch.step(cmds, 2.0)
    assert st2.landed[0] and st2.p[0, 2] == 0.0 and np.all(st2.v[0] == 0.0)
