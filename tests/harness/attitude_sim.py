"""A rest-to-rest attitude simulation of the rigid body (11)-(12) under an attitude law, with no saturation (as
Fig. 4/5 of the paper): what the law tests check convergence and decoupling on."""

from __future__ import annotations

import numpy as np

from tests.harness.paths import CONFIGS
from tiltlink.control import quat
from tiltlink.control.attitude_error import attitude_error, reduced_angle, yaw_angle
from tiltlink.control.config import load_config

CFG = load_config(CONFIGS / "hummingbird.toml")
G, J = CFG.attitude, CFG.inertia


def simulate_attitude(law, q_e0, T=2.0, dt=5e-4, exact=False, tz0=False):
    """Rest-to-rest reorientation with (11)-(12), no saturation (as Fig. 4/5); returns (t, red, yaw) series."""
    q_d = quat.IDENTITY
    q = quat.inv(q_e0)  # q_e = q_d ⊗ q⁻¹ = q_e0
    w = np.zeros(3)
    Jv = np.array(J)
    out = []

    def f(qq, ww):
        tau = np.array(law(qq, tuple(ww), q_d, (0, 0, 0), (0, 0, 0), G, J, exact))
        if tz0:
            tau[2] = 0.0
        dw = (np.cross(Jv * ww, ww) + tau) / Jv  # (12)
        return np.array(quat.derivative(qq, tuple(ww))), dw

    for i in range(int(T / dt)):
        q_e = attitude_error(q, q_d)
        out.append((i * dt, reduced_angle(q_e), yaw_angle(q_e)))
        qa = np.array(q)
        k1q, k1w = f(q, w)
        k2q, k2w = f(tuple(qa + 0.5 * dt * k1q), w + 0.5 * dt * k1w)
        k3q, k3w = f(tuple(qa + 0.5 * dt * k2q), w + 0.5 * dt * k2w)
        k4q, k4w = f(tuple(qa + dt * k3q), w + dt * k3w)
        q = quat.normalize(tuple(qa + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)))
        w = w + dt / 6 * (k1w + 2 * k2w + 2 * k3w + k4w)
    return np.array(out)
