"""N vehicles at once: the equations of :mod:`sitl.dynamics`, vectorized with numpy, for Monte Carlo studies.

Same frames, same RK4 with the exact rotor-lag blend, same ground rule, same drag/damping/wind; every
physical parameter may differ per vehicle (pass a list of VehicleParams with one rotor count and one physics
rate), the commands are an (N, n_rotors) array. Internally the state is a (13, N) array of rows
p(3), v(3), q(4), w(3) so that each row operation is one contiguous numpy call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sitl.config import VehicleParams
from sitl.dynamics import mixer_matrix

__all__ = ["BatchState", "VehicleBatch"]


@dataclass
class BatchState:
    """States of N vehicles, paper frames (see :class:`sitl.dynamics.State`); arrays are copies."""

    p: np.ndarray
    """Position [m], world, (N, 3)."""
    v: np.ndarray
    """Velocity [m/s], world, (N, 3)."""
    q: np.ndarray
    """Attitude, Hamilton (w, x, y, z) body -> world, (N, 4)."""
    w: np.ndarray
    """Angular velocity [rad/s], body, (N, 3)."""
    u: np.ndarray
    """Actual rotor thrusts [N], (N, n_rotors)."""
    t: float
    """Simulated time [s]."""
    landed: np.ndarray
    """On the ground, (N,) bool."""

    @classmethod
    def hover_at(cls, n: int, n_rotors: int, altitude: float) -> BatchState:
        """N vehicles at rest, level, at ``altitude`` [m] (rotors stopped; give them thrust yourself)."""
        q = np.zeros((n, 4))
        q[:, 0] = 1.0
        p = np.zeros((n, 3))
        p[:, 2] = altitude
        z = np.zeros((n, 3))
        return cls(p, z.copy(), q, z.copy(), np.zeros((n, n_rotors)), 0.0, np.asarray(p[:, 2] <= 0.0))


class VehicleBatch:
    """N simulated vehicles stepped together. ``n`` copies of one vehicle, or one vehicle per params entry."""

    def __init__(
        self,
        params: VehicleParams | Sequence[VehicleParams],
        n: int | None = None,
        state: BatchState | None = None,
        seed: int | None = None,
    ) -> None:
        plist = [params] * (1 if n is None else n) if isinstance(params, VehicleParams) else list(params)
        if n is not None and len(plist) != n:
            raise ValueError(f"n = {n} but {len(plist)} parameter sets were given")
        if not plist:
            raise ValueError("need at least one vehicle")
        nr = plist[0].n_rotors
        rate = plist[0].sim.physics_rate_hz
        if any(p.n_rotors != nr or p.sim.physics_rate_hz != rate for p in plist):
            raise ValueError("all vehicles of a batch need the same rotor count and physics rate")
        self.params = plist
        self.n, self.n_rotors = len(plist), nr
        self._h = 1.0 / rate

        def col(get: object) -> np.ndarray:
            return np.array([get(p) for p in plist], dtype=float)  # type: ignore[operator]

        self._m_inv = 1.0 / col(lambda p: p.mass)
        self._g = col(lambda p: p.gravity)
        j = np.array([p.inertia for p in plist], dtype=float).T
        self._aj = np.stack([(j[1] - j[2]) / j[0], (j[2] - j[0]) / j[1], (j[0] - j[1]) / j[2]])
        self._ij = 1.0 / j
        self._cd = col(lambda p: p.sim.linear_drag) * self._m_inv
        self._dw = col(lambda p: p.sim.angular_damping)
        self._m_inv2 = 2.0 * self._m_inv
        self._has_drag = bool(np.any(self._cd != 0.0))
        self._has_damping = bool(np.any(self._dw != 0.0))
        self._has_gyro_z = bool(np.any(self._aj[2] != 0.0))
        self._tau = col(lambda p: p.time_constant)
        self._u_min = col(lambda p: p.u_min)[None, :]
        self._u_max = col(lambda p: p.u_max)[None, :]
        self._weight = col(lambda p: p.mass * p.gravity)
        self._b = np.stack([mixer_matrix(p) for p in plist], axis=-1)  # (4, n_rotors, N)
        same = all(np.array_equal(self._b[..., 0], self._b[..., i]) for i in range(1, self.n))
        self._b_common = np.ascontiguousarray(self._b[..., 0]) if same else None  # one matrix: one matmul
        self._lag = bool(np.any(self._tau > 0.0))
        with np.errstate(divide="ignore"):
            self._inv_tau = np.where(self._tau > 0.0, 1.0 / np.where(self._tau > 0.0, self._tau, 1.0), np.inf)
        self._decay_cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._wind_base = np.array([p.sim.wind for p in plist], dtype=float).T  # (3, N)
        self._gust_a = col(lambda p: p.sim.gust_amplitude)
        self._gust_om = np.array(
            [2.0 * math.pi / p.sim.gust_period if p.sim.gust_amplitude > 0 else 0.0 for p in plist]
        )
        rng = np.random.default_rng([plist[0].sim.seed if seed is None else seed, 3])
        self._gust_phase = rng.uniform(0.0, 2.0 * math.pi, (3, self.n))
        self._gusty = bool(np.any(self._gust_a > 0.0))
        self._noise_rng = np.random.default_rng([plist[0].sim.seed if seed is None else seed, 4])
        self._acc_density = col(lambda p: p.sim.accel_noise_density)[:, None]
        self._gyr_density = col(lambda p: p.sim.gyro_noise_density)[:, None]
        self._acc_bias = np.array([p.sim.accel_bias for p in plist], dtype=float)
        self._gyr_bias = np.array([p.sim.gyro_bias for p in plist], dtype=float)
        self._last_imu_t: float | None = None
        self._work: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._x = np.zeros((13, self.n))
        self._x[6] = 1.0
        self._u = np.zeros((nr, self.n))
        self._t = 0.0
        self.landed = np.ones(self.n, dtype=bool)
        if state is not None:
            self.state = state

    # -- state ---------------------------------------------------------------------------------------------
    @property
    def state(self) -> BatchState:
        x = self._x
        return BatchState(
            p=x[0:3].T.copy(), v=x[3:6].T.copy(), q=x[6:10].T.copy(), w=x[10:13].T.copy(),
            u=self._u.T.copy(), t=self._t, landed=self.landed.copy(),
        )  # fmt: skip

    @state.setter
    def state(self, st: BatchState) -> None:
        x = np.empty((13, self.n))
        x[0:3], x[3:6], x[10:13] = np.asarray(st.p, float).T, np.asarray(st.v, float).T, np.asarray(st.w, float).T
        q = np.asarray(st.q, float).T
        x[6:10] = q / np.linalg.norm(q, axis=0)
        if not np.all(np.isfinite(x)):
            raise ValueError("state must be finite, with nonzero quaternions")
        self._x, self._u, self._t = x, np.asarray(st.u, float).T.reshape(self.n_rotors, self.n).copy(), float(st.t)
        self.landed = x[2] <= 0.0
        self._ground(self.landed)

    def _ground(self, mask: np.ndarray) -> None:
        if not np.any(mask):
            return
        x = self._x
        qw, qx, qy, qz = x[6:10, mask]
        yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        x[2:6, mask] = 0.0
        x[10:13, mask] = 0.0
        x[6, mask], x[7, mask], x[8, mask], x[9, mask] = np.cos(0.5 * yaw), 0.0, 0.0, np.sin(0.5 * yaw)

    def mixer(self) -> np.ndarray:
        """(N, 4, n_rotors): B per vehicle, (f, tau_x, tau_y, tau_z) = B u, paper frame."""
        return np.moveaxis(self._b, -1, 0).copy()

    # -- integration ---------------------------------------------------------------------------------------
    def _wrench(self, u: np.ndarray) -> np.ndarray:
        """(4, N) wrench from (n_rotors, N) thrusts."""
        if self._b_common is not None:
            return self._b_common @ u
        b = self._b
        out = b[:, 0, :] * u[0]
        for i in range(1, self.n_rotors):
            out += b[:, i, :] * u[i]
        return out

    def _decay(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Rotor-lag factors (exp(-h/2T), exp(-h/T)) per vehicle for a substep of h [s] (cached)."""
        got = self._decay_cache.get(h)
        if got is None:
            got = (np.exp(-0.5 * h * self._inv_tau), np.exp(-h * self._inv_tau))
            if len(self._decay_cache) < 16:
                self._decay_cache[h] = got
        return got

    def _wind(self, t: float) -> np.ndarray:
        if not self._gusty:
            return self._wind_base
        return self._wind_base + self._gust_a * np.sin(self._gust_om * t + self._gust_phase)

    def _buffers(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Three reusable (13, n) work arrays for the RK4 stages."""
        if self._work is None or self._work[0].shape[1] != n:
            self._work = (np.empty((13, n)), np.empty((13, n)), np.empty((13, n)))
        return self._work

    def _deriv(self, x: np.ndarray, wr: np.ndarray, wind: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Time derivative of the (13, N) state into ``k`` for the (4, N) wrench and (3, N) wind (zero terms
        skipped); returns ``k``."""
        vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = x[3:13]
        f2m = wr[0] * self._m_inv2
        k[0:3] = x[3:6]
        np.multiply(qx * qz + qw * qy, f2m, out=k[3])
        np.multiply(qy * qz - qw * qx, f2m, out=k[4])
        np.multiply(1.0 - 2.0 * (qx * qx + qy * qy), 0.5 * f2m, out=k[5])
        k[5] -= self._g
        if self._has_drag:
            cd = self._cd
            k[3] -= cd * (vx - wind[0])
            k[4] -= cd * (vy - wind[1])
            k[5] -= cd * (vz - wind[2])
        hx, hy, hz = 0.5 * wx, 0.5 * wy, 0.5 * wz
        np.negative(qx * hx + qy * hy + qz * hz, out=k[6])
        np.add(qw * hx, qy * hz - qz * hy, out=k[7])
        np.add(qw * hy, qz * hx - qx * hz, out=k[8])
        np.add(qw * hz, qx * hy - qy * hx, out=k[9])
        aj, ij = self._aj, self._ij
        if self._has_damping:
            dw = self._dw
            tx, ty, tz = wr[1] - dw * wx, wr[2] - dw * wy, wr[3] - dw * wz
        else:
            tx, ty, tz = wr[1], wr[2], wr[3]
        np.multiply(tx, ij[0], out=k[10])
        k[10] += aj[0] * wy * wz
        np.multiply(ty, ij[1], out=k[11])
        k[11] += aj[1] * wz * wx
        np.multiply(tz, ij[2], out=k[12])
        if self._has_gyro_z:
            k[12] += aj[2] * wx * wy
        return k

    def step(self, u_cmd: np.ndarray | Sequence[float], dt: float) -> BatchState:
        """Advance dt [s] holding u_cmd [N] ((N, n_rotors) or (n_rotors,) for all); returns the new states.

        Commands are clamped as in :meth:`sitl.dynamics.Vehicle.step` (NaN/<=0: stopped, else [u_min, u_max]).
        """
        self.advance(u_cmd, dt)
        return self.state

    def advance(self, u_cmd: np.ndarray | Sequence[float], dt: float) -> None:
        """:meth:`step` without building the returned BatchState (the fast path)."""
        c = np.broadcast_to(np.asarray(u_cmd, dtype=float), (self.n, self.n_rotors)).T
        with np.errstate(invalid="ignore"):
            uc = np.where(c > 0.0, np.clip(c, self._u_min, self._u_max), 0.0)
        if not (dt >= 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        h = self._h
        nsub = max(1, math.ceil(dt / h - 1e-9)) if dt > 0.0 else 0
        wc = self._wrench(uc)
        lag = self._lag
        w0 = self._wrench(self._u) if lag else wc
        for i in range(nsub):
            hi = h if i < nsub - 1 else dt - (nsub - 1) * h
            if lag:
                a_half, a_one = self._decay(hi)
                u1 = uc + (self._u - uc) * a_one
            else:
                a_half = a_one = 0.0
                u1, w0 = uc, wc
            t = self._t
            x = self._x
            landed = self.landed
            if np.any(landed):
                up = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])
                lift = u1.sum(axis=0) * up > self._weight
                landed = landed & ~lift
            d = w0 - wc
            wh = wc + a_half * d
            w1 = wc + a_one * d
            hh = 0.5 * hi
            if self._gusty:
                wind_a, wind_b, wind_c = self._wind(t), self._wind(t + hh), self._wind(t + hi)
            else:
                wind_a = wind_b = wind_c = self._wind_base
            buf = self._buffers(x.shape[1])
            acc = self._deriv(x, w0, wind_a, buf[0])  # k1
            xs = np.multiply(acc, hh, out=buf[2])
            xs += x
            k = self._deriv(xs, wh, wind_b, buf[1])  # k2
            acc += k
            acc += k
            np.multiply(k, hh, out=xs)
            xs += x
            k = self._deriv(xs, wh, wind_b, buf[1])  # k3
            acc += k
            acc += k
            np.multiply(k, hi, out=xs)
            xs += x
            acc += self._deriv(xs, w1, wind_c, buf[1])  # k4
            acc *= hi / 6.0
            xn = acc + x
            xn[6:10] /= np.sqrt(np.einsum("ij,ij->j", xn[6:10], xn[6:10]))
            if np.any(landed):
                xn[:, landed] = x[:, landed]
            self._x, self._u, self._t = xn, np.array(u1, dtype=float), t + hi
            w0 = w1  # the wrench is linear in u: this is the wrench of the new thrusts
            touch = (xn[2] < 0.0) & ~landed
            self.landed = landed | touch
            self._ground(touch)

    # -- sensors -------------------------------------------------------------------------------------------
    def true_specific_force(self) -> np.ndarray:
        """(N, 3) specific force [m/s^2], body frame (+g up at rest on the ground)."""
        x = self._x
        qw, qx, qy, qz = x[6:10]
        fm = self._u.sum(axis=0) * self._m_inv
        wind = self._wind(self._t)
        a = np.empty((3, self.n))
        a[0] = 2.0 * (qx * qz + qw * qy) * fm - self._cd * (x[3] - wind[0])
        a[1] = 2.0 * (qy * qz - qw * qx) * fm - self._cd * (x[4] - wind[1])
        a[2] = (1.0 - 2.0 * (qx * qx + qy * qy)) * fm - self._cd * (x[5] - wind[2])
        a[:, self.landed] = 0.0
        a[2, self.landed] = self._g[self.landed]
        # world -> body: R^T a
        r = np.empty((3, 3, self.n))
        r[0, 0], r[0, 1], r[0, 2] = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
        r[1, 0], r[1, 1], r[1, 2] = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
        r[2, 0], r[2, 1], r[2, 2] = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
        return np.einsum("ijn,in->nj", r, a)

    def imu(self) -> tuple[np.ndarray, np.ndarray]:
        """((N, 3) specific force [m/s^2], (N, 3) rate [rad/s]), body frame, with bias and noise.

        Noise per sample: density / sqrt(time since the previous call) (one physics step the first time).
        """
        last = self._last_imu_t
        interval = self._t - last if last is not None and self._t > last else self._h
        self._last_imu_t = self._t
        acc = self.true_specific_force() + self._acc_bias
        gyr = self._x[10:13].T + self._gyr_bias
        if np.any(self._acc_density > 0.0) or np.any(self._gyr_density > 0.0):
            noise = self._noise_rng.standard_normal((2, self.n, 3)) / math.sqrt(interval)
            acc = acc + self._acc_density * noise[0]
            gyr = gyr + self._gyr_density * noise[1]
        return acc, gyr
