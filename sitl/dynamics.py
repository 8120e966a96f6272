"""Single-vehicle quadcopter dynamics, paper eqs. (9)-(12), integrated with fixed-step RK4 on plain floats.

Frames (the paper's): world x north, y west, z up (gravity along -z); body x forward, y left, z up (thrust
along +z). ``q`` is the Hamilton quaternion (w, x, y, z) rotating body vectors into the world frame, which is
numerically the paper's attitude quaternion (see ../shared/notes/paper-notes.md).

Equations (with the optional [sim] terms, all zero by default):

    m p'' = R(q) (0, 0, f) - m g e_z - c_d (p' - wind(t))          (10) + linear drag
    q'    = 1/2 q (x)_H (0, omega)                                 (11)
    J w'  = J w x w + tau - d_w w                                  (12) + angular damping
    u'    = (u_cmd - u) / T          (first-order rotor lag, solved exactly; T = 0: u = u_cmd)
    (f, tau) = B u,  tau_x = sum y_i u_i, tau_y = -sum x_i u_i, tau_z = kappa sum s_i u_i   (9)

Ground: the plane z = 0. The vehicle starts landed at the origin, level; while landed it stays put (the
rotors still spin up) until the vertical thrust exceeds its weight. Reaching z < 0 in flight is an
inelastic touchdown: z = 0, velocity and body rates zeroed, attitude levelled (yaw kept).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from sitl.config import VehicleParams
from sitl.sensors import ImuNoise, Wind

__all__ = ["State", "Vehicle", "mixer_matrix", "thrust_from_command"]


@dataclass
class State:
    """Vehicle state in the paper's frames. Arrays are float64 copies: changing them does not move the vehicle."""

    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Position [m], world (x north, y west, z up), shape (3,)."""
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Velocity [m/s], world, shape (3,)."""
    q: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    """Attitude, Hamilton (w, x, y, z), body -> world, unit norm, shape (4,)."""
    w: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Angular velocity [rad/s], body, shape (3,)."""
    u: np.ndarray = field(default_factory=lambda: np.zeros(4))
    """Actual rotor thrusts after the lag [N], shape (n_rotors,)."""
    t: float = 0.0
    """Simulated time [s]."""


def thrust_from_command(c: float, params: VehicleParams) -> float:
    """Rotor thrust [N] for a normalized motor command c in 0..1 (HIL_ACTUATOR_CONTROLS).

    Curve (PX4's THR_MDL_FAC model): thrust = u_max (f c^2 + (1 - f) c), f = ``thrust_model_factor``
    (linear when f = 0). NaN or c <= 0 stops the rotor (0 N); otherwise the result is clamped to
    [u_min, u_max] (c > 1 and +inf give u_max).
    """
    c = float(c)
    if not c > 0.0:  # also catches NaN
        return 0.0
    if c >= 1.0:
        return float(params.u_max)
    f = params.thrust_model_factor
    thrust = params.u_max * (f * c * c + (1.0 - f) * c)
    return min(max(thrust, params.u_min), params.u_max)


def mixer_matrix(params: VehicleParams) -> np.ndarray:
    """4 x n matrix B with (f, tau_x, tau_y, tau_z) = B u, paper frame, eq. (9) for the plus layout [-, m, m, N m/N]."""
    n = params.n_rotors
    b = np.empty((4, n))
    for i, ((x, y), s) in enumerate(zip(params.positions, params.spin, strict=True)):
        b[:, i] = (1.0, y, -x, s * params.kappa)
    return b


def _clamp_commands(u_cmd: Sequence[float] | np.ndarray, n: int, u_min: float, u_max: float) -> list[float]:
    """Commanded thrusts [N] -> clamped list: NaN/<=0 -> 0 (stopped), others into [u_min, u_max]."""
    if len(u_cmd) != n:
        raise ValueError(f"expected {n} rotor thrusts, got {len(u_cmd)}")
    out = []
    for c in u_cmd:
        c = float(c)
        out.append(0.0 if not c > 0.0 else (u_min if c < u_min else (u_max if c > u_max else c)))
    return out


def _level(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float, float]:
    """The yaw-only quaternion with the same heading as q."""
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)


Kernel = Callable[..., tuple[float, ...]]


def _make_rk4(params: VehicleParams) -> Kernel:
    """One RK4 substep on 13 floats (p, v, q, w) with the wrench blended along the exact rotor-lag solution."""
    m_inv = 1.0 / params.mass
    g = params.gravity
    jx, jy, jz = params.inertia
    ajx, ajy, ajz = (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz
    ijx, ijy, ijz = 1.0 / jx, 1.0 / jy, 1.0 / jz
    cd = params.sim.linear_drag * m_inv
    dw = params.sim.angular_damping

    def deriv(
        vx: float,
        vy: float,
        vz: float,
        qw: float,
        qx: float,
        qy: float,
        qz: float,
        wx: float,
        wy: float,
        wz: float,
        f: float,
        tx: float,
        ty: float,
        tz: float,
        ux: float,
        uy: float,
        uz: float,
    ) -> tuple[float, ...]:
        fm = f * m_inv
        ax = 2.0 * (qx * qz + qw * qy) * fm - cd * (vx - ux)
        ay = 2.0 * (qy * qz - qw * qx) * fm - cd * (vy - uy)
        az = (1.0 - 2.0 * (qx * qx + qy * qy)) * fm - g - cd * (vz - uz)
        return (
            ax, ay, az,
            -0.5 * (qx * wx + qy * wy + qz * wz),
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy + qz * wx - qx * wz),
            0.5 * (qw * wz + qx * wy - qy * wx),
            ajx * wy * wz + (tx - dw * wx) * ijx,
            ajy * wz * wx + (ty - dw * wy) * ijy,
            ajz * wx * wy + (tz - dw * wz) * ijz,
        )  # fmt: skip

    def rk4(
        s: tuple[float, ...],
        w0: tuple[float, ...],
        wc: tuple[float, ...],
        a_half: float,
        a_one: float,
        wind0: tuple[float, ...],
        wind_half: tuple[float, ...],
        wind1: tuple[float, ...],
        h: float,
    ) -> tuple[float, ...]:
        px, py, pz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = s
        f0, tx0, ty0, tz0 = w0
        fc, txc, tyc, tzc = wc
        df, dtx, dty, dtz = f0 - fc, tx0 - txc, ty0 - tyc, tz0 - tzc
        fh, txh, tyh, tzh = fc + a_half * df, txc + a_half * dtx, tyc + a_half * dty, tzc + a_half * dtz
        hh = 0.5 * h
        k1 = deriv(vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, f0, tx0, ty0, tz0, *wind0)
        v2x, v2y, v2z = vx + hh * k1[0], vy + hh * k1[1], vz + hh * k1[2]
        k2 = deriv(
            v2x, v2y, v2z, qw + hh * k1[3], qx + hh * k1[4], qy + hh * k1[5], qz + hh * k1[6],
            wx + hh * k1[7], wy + hh * k1[8], wz + hh * k1[9], fh, txh, tyh, tzh, *wind_half,
        )  # fmt: skip
        v3x, v3y, v3z = vx + hh * k2[0], vy + hh * k2[1], vz + hh * k2[2]
        k3 = deriv(
            v3x, v3y, v3z, qw + hh * k2[3], qx + hh * k2[4], qy + hh * k2[5], qz + hh * k2[6],
            wx + hh * k2[7], wy + hh * k2[8], wz + hh * k2[9], fh, txh, tyh, tzh, *wind_half,
        )  # fmt: skip
        v4x, v4y, v4z = vx + h * k3[0], vy + h * k3[1], vz + h * k3[2]
        k4 = deriv(
            v4x, v4y, v4z, qw + h * k3[3], qx + h * k3[4], qy + h * k3[5], qz + h * k3[6],
            wx + h * k3[7], wy + h * k3[8], wz + h * k3[9],
            fc + a_one * df, txc + a_one * dtx, tyc + a_one * dty, tzc + a_one * dtz, *wind1,
        )  # fmt: skip
        h6 = h / 6.0
        nqw = qw + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
        nqx = qx + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
        nqy = qy + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
        nqz = qz + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
        inv = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
        return (
            px + h6 * (vx + 2.0 * (v2x + v3x) + v4x),
            py + h6 * (vy + 2.0 * (v2y + v3y) + v4y),
            pz + h6 * (vz + 2.0 * (v2z + v3z) + v4z),
            vx + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            vy + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            vz + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
            nqw * inv, nqx * inv, nqy * inv, nqz * inv,
            wx + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
            wy + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
            wz + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
        )  # fmt: skip

    return rk4


class Vehicle:
    """One simulated quadcopter (any rotor count) in the paper's frames.

    ``state`` is a fresh :class:`State` snapshot on every read; assigning a State moves the vehicle (a state
    at or below z = 0 puts it on the ground, levelled, at rest). ``landed`` is True while on the ground.
    """

    def __init__(self, params: VehicleParams, state: State | None = None, seed: int | None = None) -> None:
        self.params = params
        self.n_rotors = params.n_rotors
        self._h = 1.0 / params.sim.physics_rate_hz
        self._rk4 = _make_rk4(params)
        self._b = mixer_matrix(params)
        self._ys = tuple(float(y) for _, y in params.positions)
        self._xs = tuple(-float(x) for x, _ in params.positions)
        self._ks = tuple(s * params.kappa for s in params.spin)
        self._weight = params.mass * params.gravity
        self.wind = Wind(params.sim, seed)
        self.noise = ImuNoise(params.sim, seed)
        self._last_imu_t: float | None = None
        self._s: tuple[float, ...] = (0.0,) * 6 + (1.0, 0.0, 0.0, 0.0) + (0.0,) * 3
        self._u: list[float] = [0.0] * self.n_rotors
        self._t = 0.0
        self.landed = True
        if state is not None:
            self.state = state

    # -- state ---------------------------------------------------------------------------------------------
    @property
    def state(self) -> State:
        s = self._s
        return State(
            p=np.array(s[0:3]), v=np.array(s[3:6]), q=np.array(s[6:10]), w=np.array(s[10:13]),
            u=np.array(self._u), t=self._t,
        )  # fmt: skip

    @state.setter
    def state(self, st: State) -> None:
        q = np.asarray(st.q, dtype=float)
        vals = [*np.asarray(st.p, float), *np.asarray(st.v, float), *(q / np.linalg.norm(q)),
                *np.asarray(st.w, float)]  # fmt: skip
        if len(vals) != 13 or not all(math.isfinite(x) for x in vals):
            raise ValueError("state needs finite p (3), v (3), q (4, nonzero), w (3)")
        u = [float(x) for x in np.asarray(st.u, float).ravel()]
        if len(u) != self.n_rotors and not any(u):  # the default State() (4 stopped rotors) fits any vehicle
            u = [0.0] * self.n_rotors
        if len(u) != self.n_rotors:
            raise ValueError(f"state.u needs {self.n_rotors} rotor thrusts, got {len(u)}")
        self._s, self._u, self._t = tuple(float(x) for x in vals), u, float(st.t)
        self.landed = self._s[2] <= 0.0
        if self.landed:
            self._ground()

    def _ground(self) -> None:
        s = self._s
        self._s = (s[0], s[1], 0.0, 0.0, 0.0, 0.0, *_level(*s[6:10]), 0.0, 0.0, 0.0)

    def mixer(self) -> np.ndarray:
        """4 x n matrix B: (f, tau_x, tau_y, tau_z) = B u [N, N m], paper frame."""
        return self._b.copy()

    def _wrench(self, u: Sequence[float]) -> tuple[float, float, float, float]:
        f = tx = ty = tz = 0.0
        for ui, y, mx, k in zip(u, self._ys, self._xs, self._ks, strict=False):
            f += ui
            tx += y * ui
            ty += mx * ui
            tz += k * ui
        return f, tx, ty, tz

    # -- integration ---------------------------------------------------------------------------------------
    def step(self, u_cmd: Sequence[float] | np.ndarray, dt: float) -> State:
        """Advance dt [s] holding the commanded rotor thrusts u_cmd [N]; returns the new state.

        Commands are clamped to [u_min, u_max]; NaN or <= 0 means a stopped rotor (0 N). dt is covered by
        fixed RK4 substeps of 1/physics_rate_hz, the last one shorter if dt is not a multiple.
        """
        self.advance(u_cmd, dt)
        return self.state

    def advance(self, u_cmd: Sequence[float] | np.ndarray, dt: float) -> None:
        """:meth:`step` without building the returned State (the fast path)."""
        p = self.params
        uc = _clamp_commands(u_cmd, self.n_rotors, p.u_min, p.u_max)
        if not (dt >= 0.0 and math.isfinite(dt)):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        h = self._h
        n = max(1, math.ceil(dt / h - 1e-9)) if dt > 0.0 else 0
        wc = self._wrench(uc)
        tau = p.time_constant
        wind = self.wind
        for i in range(n):
            hi = h if i < n - 1 else dt - (n - 1) * h
            if tau > 0.0:
                a_half, a_one = math.exp(-0.5 * hi / tau), math.exp(-hi / tau)
                u0 = self._u
                u1 = [c + (a - c) * a_one for a, c in zip(u0, uc, strict=True)]
                w0 = self._wrench(u0)
            else:
                a_half = a_one = 0.0
                u1 = uc
                w0 = wc
            t = self._t
            if self.landed:
                s = self._s
                up = 1.0 - 2.0 * (s[7] * s[7] + s[8] * s[8])  # world z of the thrust axis
                if sum(u1) * up <= self._weight:
                    self._u, self._t = list(u1), t + hi
                    continue
                self.landed = False
            if wind.steady:
                w_a = w_b = w_c = wind.base
            else:
                w_a, w_b, w_c = wind.at(t), wind.at(t + 0.5 * hi), wind.at(t + hi)
            self._s = self._rk4(self._s, w0, wc, a_half, a_one, w_a, w_b, w_c, hi)
            self._u, self._t = list(u1), t + hi
            if self._s[2] < 0.0:
                self.landed = True
                self._ground()

    # -- sensors -------------------------------------------------------------------------------------------
    def true_specific_force(self) -> tuple[float, float, float]:
        """Specific force [m/s^2] in the body frame (what an ideal accelerometer reads; +g up at rest)."""
        s = self._s
        qw, qx, qy, qz = s[6:10]
        p = self.params
        if self.landed:
            fx, fy, fz = 0.0, 0.0, p.gravity  # thrust + ground reaction balance gravity
        else:
            wx, wy, wz = self.wind.at(self._t)
            cd = p.sim.linear_drag / p.mass
            fm = sum(self._u) / p.mass
            # world-frame non-gravitational acceleration: thrust + drag
            dx, dy, dz = -cd * (s[3] - wx), -cd * (s[4] - wy), -cd * (s[5] - wz)
            fx = 2.0 * (qx * qz + qw * qy) * fm + dx
            fy = 2.0 * (qy * qz - qw * qx) * fm + dy
            fz = (1.0 - 2.0 * (qx * qx + qy * qy)) * fm + dz
        # rotate world -> body: R(q)^T a
        r00, r01, r02 = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
        r10, r11, r12 = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
        r20, r21, r22 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)
        return (
            r00 * fx + r10 * fy + r20 * fz,
            r01 * fx + r11 * fy + r21 * fz,
            r02 * fx + r12 * fy + r22 * fz,
        )

    def imu(self) -> tuple[np.ndarray, np.ndarray]:
        """(specific force [m/s^2], angular rate [rad/s]), body frame, with the configured bias and noise.

        The noise of a sample covers the simulated time since the previous call (one physics step for the
        first call or when no time has passed).
        """
        last = self._last_imu_t
        interval = self._t - last if last is not None and self._t > last else self._h
        self._last_imu_t = self._t
        return self.noise.apply(self.true_specific_force(), self._s[10:13], interval)
