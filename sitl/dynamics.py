"""Single-vehicle quadcopter dynamics, paper eqs. (9)-(12), integrated with fixed-step RK4 on plain floats.

Frames (the paper's): world x north, y west, z up (gravity along -z); body x forward, y left, z up (thrust
along +z). ``q`` is the Hamilton quaternion (w, x, y, z) rotating body vectors into the world frame, which is
numerically the paper's attitude quaternion (the paper's product (3) is the reversed Hamilton product and its
R(q) of (5) maps world to body coordinates; see docs/architecture.md#frames-and-conventions).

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
        """One classical RK4 step of h [s]; the four stages are written out (no calls: this is the hot path)."""
        px, py, pz, vx1, vy1, vz1, qw1, qx1, qy1, qz1, wx1, wy1, wz1 = s
        f0, tx0, ty0, tz0 = w0
        fc, txc, tyc, tzc = wc
        df, dtx, dty, dtz = f0 - fc, tx0 - txc, ty0 - tyc, tz0 - tzc
        fh, txh, tyh, tzh = fc + a_half * df, txc + a_half * dtx, tyc + a_half * dty, tzc + a_half * dtz
        f1, tx1, ty1, tz1 = fc + a_one * df, txc + a_one * dtx, tyc + a_one * dty, tzc + a_one * dtz
        u0x, u0y, u0z = wind0
        uhx, uhy, uhz = wind_half
        u1x, u1y, u1z = wind1
        hh = 0.5 * h
        # stage 1
        fm = f0 * m_inv
        a1x = 2.0 * (qx1 * qz1 + qw1 * qy1) * fm - cd * (vx1 - u0x)
        a1y = 2.0 * (qy1 * qz1 - qw1 * qx1) * fm - cd * (vy1 - u0y)
        a1z = (1.0 - 2.0 * (qx1 * qx1 + qy1 * qy1)) * fm - g - cd * (vz1 - u0z)
        e1w = -0.5 * (qx1 * wx1 + qy1 * wy1 + qz1 * wz1)
        e1x = 0.5 * (qw1 * wx1 + qy1 * wz1 - qz1 * wy1)
        e1y = 0.5 * (qw1 * wy1 + qz1 * wx1 - qx1 * wz1)
        e1z = 0.5 * (qw1 * wz1 + qx1 * wy1 - qy1 * wx1)
        b1x = ajx * wy1 * wz1 + (tx0 - dw * wx1) * ijx
        b1y = ajy * wz1 * wx1 + (ty0 - dw * wy1) * ijy
        b1z = ajz * wx1 * wy1 + (tz0 - dw * wz1) * ijz
        vx2, vy2, vz2 = vx1 + hh * a1x, vy1 + hh * a1y, vz1 + hh * a1z
        qw2, qx2, qy2, qz2 = qw1 + hh * e1w, qx1 + hh * e1x, qy1 + hh * e1y, qz1 + hh * e1z
        wx2, wy2, wz2 = wx1 + hh * b1x, wy1 + hh * b1y, wz1 + hh * b1z
        # stage 2
        fm = fh * m_inv
        a2x = 2.0 * (qx2 * qz2 + qw2 * qy2) * fm - cd * (vx2 - uhx)
        a2y = 2.0 * (qy2 * qz2 - qw2 * qx2) * fm - cd * (vy2 - uhy)
        a2z = (1.0 - 2.0 * (qx2 * qx2 + qy2 * qy2)) * fm - g - cd * (vz2 - uhz)
        e2w = -0.5 * (qx2 * wx2 + qy2 * wy2 + qz2 * wz2)
        e2x = 0.5 * (qw2 * wx2 + qy2 * wz2 - qz2 * wy2)
        e2y = 0.5 * (qw2 * wy2 + qz2 * wx2 - qx2 * wz2)
        e2z = 0.5 * (qw2 * wz2 + qx2 * wy2 - qy2 * wx2)
        b2x = ajx * wy2 * wz2 + (txh - dw * wx2) * ijx
        b2y = ajy * wz2 * wx2 + (tyh - dw * wy2) * ijy
        b2z = ajz * wx2 * wy2 + (tzh - dw * wz2) * ijz
        vx3, vy3, vz3 = vx1 + hh * a2x, vy1 + hh * a2y, vz1 + hh * a2z
        qw3, qx3, qy3, qz3 = qw1 + hh * e2w, qx1 + hh * e2x, qy1 + hh * e2y, qz1 + hh * e2z
        wx3, wy3, wz3 = wx1 + hh * b2x, wy1 + hh * b2y, wz1 + hh * b2z
        # stage 3
        fm = fh * m_inv
        a3x = 2.0 * (qx3 * qz3 + qw3 * qy3) * fm - cd * (vx3 - uhx)
        a3y = 2.0 * (qy3 * qz3 - qw3 * qx3) * fm - cd * (vy3 - uhy)
        a3z = (1.0 - 2.0 * (qx3 * qx3 + qy3 * qy3)) * fm - g - cd * (vz3 - uhz)
        e3w = -0.5 * (qx3 * wx3 + qy3 * wy3 + qz3 * wz3)
        e3x = 0.5 * (qw3 * wx3 + qy3 * wz3 - qz3 * wy3)
        e3y = 0.5 * (qw3 * wy3 + qz3 * wx3 - qx3 * wz3)
        e3z = 0.5 * (qw3 * wz3 + qx3 * wy3 - qy3 * wx3)
        b3x = ajx * wy3 * wz3 + (txh - dw * wx3) * ijx
        b3y = ajy * wz3 * wx3 + (tyh - dw * wy3) * ijy
        b3z = ajz * wx3 * wy3 + (tzh - dw * wz3) * ijz
        vx4, vy4, vz4 = vx1 + h * a3x, vy1 + h * a3y, vz1 + h * a3z
        qw4, qx4, qy4, qz4 = qw1 + h * e3w, qx1 + h * e3x, qy1 + h * e3y, qz1 + h * e3z
        wx4, wy4, wz4 = wx1 + h * b3x, wy1 + h * b3y, wz1 + h * b3z
        # stage 4
        fm = f1 * m_inv
        a4x = 2.0 * (qx4 * qz4 + qw4 * qy4) * fm - cd * (vx4 - u1x)
        a4y = 2.0 * (qy4 * qz4 - qw4 * qx4) * fm - cd * (vy4 - u1y)
        a4z = (1.0 - 2.0 * (qx4 * qx4 + qy4 * qy4)) * fm - g - cd * (vz4 - u1z)
        e4w = -0.5 * (qx4 * wx4 + qy4 * wy4 + qz4 * wz4)
        e4x = 0.5 * (qw4 * wx4 + qy4 * wz4 - qz4 * wy4)
        e4y = 0.5 * (qw4 * wy4 + qz4 * wx4 - qx4 * wz4)
        e4z = 0.5 * (qw4 * wz4 + qx4 * wy4 - qy4 * wx4)
        b4x = ajx * wy4 * wz4 + (tx1 - dw * wx4) * ijx
        b4y = ajy * wz4 * wx4 + (ty1 - dw * wy4) * ijy
        b4z = ajz * wx4 * wy4 + (tz1 - dw * wz4) * ijz
        h6 = h / 6.0
        nqw = qw1 + h6 * (e1w + 2.0 * (e2w + e3w) + e4w)
        nqx = qx1 + h6 * (e1x + 2.0 * (e2x + e3x) + e4x)
        nqy = qy1 + h6 * (e1y + 2.0 * (e2y + e3y) + e4y)
        nqz = qz1 + h6 * (e1z + 2.0 * (e2z + e3z) + e4z)
        inv = 1.0 / math.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
        return (
            px + h6 * (vx1 + 2.0 * (vx2 + vx3) + vx4),
            py + h6 * (vy1 + 2.0 * (vy2 + vy3) + vy4),
            pz + h6 * (vz1 + 2.0 * (vz2 + vz3) + vz4),
            vx1 + h6 * (a1x + 2.0 * (a2x + a3x) + a4x),
            vy1 + h6 * (a1y + 2.0 * (a2y + a3y) + a4y),
            vz1 + h6 * (a1z + 2.0 * (a2z + a3z) + a4z),
            nqw * inv,
            nqx * inv,
            nqy * inv,
            nqz * inv,
            wx1 + h6 * (b1x + 2.0 * (b2x + b3x) + b4x),
            wy1 + h6 * (b1y + 2.0 * (b2y + b3y) + b4y),
            wz1 + h6 * (b1z + 2.0 * (b2z + b3z) + b4z),
        )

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
        a = np.array(self._s + tuple(self._u))  # one fresh array; the fields are views of it
        return State(p=a[0:3], v=a[3:6], q=a[6:10], w=a[10:13], u=a[13:], t=self._t)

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

    @property
    def values(self) -> tuple[float, ...]:
        """The state as 13 floats (p, v, q, w), without building the arrays of ``state`` (the telemetry fast path)."""
        return self._s

    @property
    def t(self) -> float:
        """Simulated time [s] (``state.t``)."""
        return self._t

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

    def imu_values(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """:meth:`imu` as tuples of floats (the same numbers and the same noise stream, without numpy arrays)."""
        last = self._last_imu_t
        interval = self._t - last if last is not None and self._t > last else self._h
        self._last_imu_t = self._t
        return self.noise.apply_floats(self.true_specific_force(), self._s[10:13], interval)
