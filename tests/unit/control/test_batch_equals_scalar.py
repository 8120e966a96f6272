"""The batch forms in tiltlink.control.batch equal the scalar core on random inputs."""

from __future__ import annotations

import numpy as np
import pytest

from tiltlink.control import attitude_error as ae
from tiltlink.control import batch as vz
from tiltlink.control import laws, quat
from tiltlink.control.allocation import PlusPrioritized
from tiltlink.control.config import load_config

CFG = load_config("configs/hummingbird.toml")
N = 200


def _quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def test_attitude_error_and_split_match_scalar(rng: np.random.Generator) -> None:
    q, q_d = _quats(rng, N), _quats(rng, N)
    q_e = vz.attitude_error(q, q_d)
    red, yaw = vz.split(q_e)
    for i in range(N):
        ref = ae.attitude_error(tuple(q[i]), tuple(q_d[i]))
        np.testing.assert_allclose(q_e[i], ref, atol=1e-14)
        s = ae.split(ref)
        np.testing.assert_allclose(red[i], s.q_red, atol=1e-13)
        np.testing.assert_allclose(yaw[i], s.q_yaw, atol=1e-13)
        assert vz.reduced_angle(q_e[i : i + 1])[0] == pytest.approx(ae.reduced_angle(ref), abs=1e-12)
        assert vz.yaw_angle(q_e[i : i + 1])[0] == pytest.approx(ae.yaw_angle(ref), abs=1e-12)


def test_split_singularity_matches_scalar() -> None:
    q_e = np.array([[0.0, 0.6, 0.8, 0.0]])
    red, yaw = vz.split(q_e)
    s = ae.split(tuple(q_e[0]))
    np.testing.assert_array_equal(red[0], s.q_red)
    np.testing.assert_array_equal(yaw[0], s.q_yaw)


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("law", ["tilt", "conventional"])
def test_laws_match_scalar(rng: np.random.Generator, law: str, exact: bool) -> None:
    q, q_d = _quats(rng, N), _quats(rng, N)
    w, w_d, dw_d = rng.normal(scale=3.0, size=(3, N, 3))
    batch = vz.tilt_prioritized if law == "tilt" else vz.conventional
    scalar = laws.tilt_prioritized if law == "tilt" else laws.conventional
    tau = batch(q, w, q_d, CFG.attitude, CFG.inertia, w_d, dw_d, exact)
    for i in range(N):
        ref = scalar(tuple(q[i]), tuple(w[i]), tuple(q_d[i]), tuple(w_d[i]), tuple(dw_d[i]), CFG.attitude,
                     CFG.inertia, exact)  # fmt: skip
        np.testing.assert_allclose(tau[i], ref, rtol=1e-12, atol=1e-12)


def test_allocation_matches_scalar(rng: np.random.Generator) -> None:
    g = CFG.geometry
    alloc = PlusPrioritized(g)
    f = rng.uniform(-2.0, 16.0, N)
    tau = rng.normal(scale=[0.5, 0.5, 0.1], size=(N, 3))
    hf, htau, flags = vz.allocate_plus(f, tau, g.arm_length, g.kappa, g.u_min, g.u_max)
    n_limited = 0
    for i in range(N):
        a = alloc(float(f[i]), *(float(x) for x in tau[i]))
        assert hf[i] == pytest.approx(a.f, abs=1e-12)
        np.testing.assert_allclose(htau[i], a.tau, atol=1e-12)
        assert tuple(bool(x) for x in flags[i]) == (a.tilt_limited, a.thrust_limited, a.yaw_limited)
        n_limited += a.yaw_limited
    assert 0 < n_limited < N  # the draw exercises both branches


def test_rk4_matches_scalar_kinematics_and_conserves_energy(rng: np.random.Generator) -> None:
    q, w = _quats(rng, 20), rng.normal(scale=2.0, size=(20, 3))
    J = np.asarray(CFG.inertia)
    e0 = 0.5 * np.sum(J * w * w, axis=1)
    h0 = np.linalg.norm(J * w, axis=1)
    q1, w1 = q.copy(), w.copy()
    for _ in range(1000):  # 1 s torque-free at 1 kHz
        q1, w1 = vz.rk4_attitude(q1, w1, np.zeros_like(w1), CFG.inertia, 1e-3)
    np.testing.assert_allclose(0.5 * np.sum(J * w1 * w1, axis=1), e0, rtol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(J * w1, axis=1), h0, rtol=1e-9)
    # the first derivative is eq. (11) of the scalar core
    dq, _ = vz._deriv(q, w, np.zeros_like(w), J)
    for i in range(20):
        np.testing.assert_allclose(dq[i], quat.derivative(tuple(q[i]), tuple(w[i])), atol=1e-14)


@pytest.mark.parametrize("shape_a, shape_b", [((N, 3), (N, 3)), ((1, 3), (1, 3)), ((N, 3), (3,)), ((3,), (N, 3))])
def test_cross_is_numpys_to_the_bit(rng: np.random.Generator, shape_a: tuple, shape_b: tuple) -> None:
    """The written-out cross product (the experiments' hot path) gives np.cross's bits, broadcasting included,
    over magnitudes from 1e-6 to 1e6 where a different order of operations would round differently."""
    a = rng.normal(size=shape_a) * 10.0 ** rng.integers(-6, 7, size=shape_a)
    b = rng.normal(size=shape_b) * 10.0 ** rng.integers(-6, 7, size=shape_b)
    got, want = vz.cross(a, b), np.cross(a, b)
    assert got.shape == want.shape
    assert np.array_equal(got, want)
    assert np.array_equal(vz.cross(b, a), -want)  # anti-commutative, exactly (each term's operands swap)
