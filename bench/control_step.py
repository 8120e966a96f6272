"""Benchmark: one control step (error split, tilt-prioritized law (21), prioritized allocation (41)-(47)).

``python -m bench.control_step`` prints one JSON object:
``{"us_per_step": …, "numpy_us_per_step": …, "speedup": …, "controller_us_per_step": …}``

* ``us_per_step``: tiltlink's core (``tilt_prioritized_terms`` + ``PlusPrioritized``) on the Table I vehicle;
* ``numpy_us_per_step``: the same step written straightforwardly with small numpy arrays, measured in the same
  run on the same inputs (and checked to give the same torques and rotor thrusts);
* ``controller_us_per_step``: the whole ``Controller.step`` (adds the position loop (48)-(52) and the logging
  quantities the bridge records).

Best of several repeats of a few thousand varied states, so a noisy shared machine hurts as little as possible.
"""

from __future__ import annotations

import json
import math
import random
import time
from pathlib import Path

import numpy as np

from tiltlink.control import quat
from tiltlink.control.allocation import PlusPrioritized
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, VehicleState
from tiltlink.control.laws import tilt_prioritized_terms
from tiltlink.control.reference import Reference

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "hummingbird.toml"


def numpy_step(q, w, q_d, w_d, dw_d, kp, kd, J, B_inv, u_min, u_max, l, kappa, f):
    """The same step as a straightforward numpy implementation (the baseline)."""
    q = np.asarray(q)
    q_d = np.asarray(q_d)
    qi = q * np.array([1.0, -1.0, -1.0, -1.0])
    q0, v0 = q_d[0], q_d[1:]
    p0, pv = qi[0], qi[1:]
    q_e = np.concatenate(([q0 * p0 - v0 @ pv], q0 * pv + p0 * v0 - np.cross(v0, pv)))  # (3), (13)
    e0, e = q_e[0], q_e[1:]
    skew = np.array([[0, -e[2], e[1]], [e[2], 0, -e[0]], [-e[1], e[0], 0]])
    R = (e0 * e0 - e @ e) * np.eye(3) + 2 * (np.outer(e, e) - e0 * skew)  # (5)
    w_e = R.T @ np.asarray(w_d) - np.asarray(w)  # (14)
    s = np.sqrt(e0 * e0 + e[2] * e[2])
    red = np.array([e0 * e[0] - e[1] * e[2], e0 * e[1] + e[0] * e[2], 0.0]) / s  # (18)
    yaw = np.array([0.0, 0.0, e[2]]) / s * (1.0 if e0 >= 0 else -1.0)  # (20), (22)
    Jv = np.asarray(J)
    wv = np.asarray(w)
    tau = kp[0] * red + kp[2] * yaw + kd * w_e + Jv * np.asarray(dw_d) - np.cross(Jv * wv, wv)  # (21), (23)
    tmax = (u_max - u_min) * l
    txy = np.clip(tau[:2], -tmax, tmax)  # (42)-(43)
    a = np.abs(txy) / l
    fh = np.clip(f, 4 * u_min + a.sum(), 4 * u_max - a.sum())  # (44)-(45)
    zmin = kappa * np.max([4 * u_min - fh + 2 * a[1], -4 * u_max + fh + 2 * a[0]])  # (46)
    zmax = kappa * np.min([4 * u_max - fh - 2 * a[1], -4 * u_min + fh - 2 * a[0]])
    tz = np.clip(tau[2], zmin, zmax)  # (47)
    v = np.array([fh, txy[0], txy[1], tz])
    return tau, np.clip(B_inv @ v, u_min, u_max)  # (40)


def main() -> None:
    cfg = load_config(CONFIG)
    g, gains, J = cfg.geometry, cfg.attitude, cfg.inertia
    alloc = PlusPrioritized(g)
    rng = random.Random(7)
    n = 2000
    cases = []
    for _ in range(n):
        q = quat.normalize(tuple(rng.uniform(-1, 1) for _ in range(4)))
        q_d = quat.normalize((1.0, rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-1, 1)))
        w = tuple(rng.uniform(-3, 3) for _ in range(3))
        cases.append((q, w, q_d, (0.0, 0.0, rng.uniform(-1, 1)), (0.0, 0.0, 0.0), rng.uniform(2.0, 12.0)))

    def ours():
        for q, w, q_d, w_d, dw_d, f in cases:
            tau = tilt_prioritized_terms(q, w, q_d, w_d, dw_d, gains, J).tau
            alloc(f, tau[0], tau[1], tau[2])

    kp = np.array([gains.kp_xy, gains.kp_xy, gains.kp_z])
    kd = np.array([gains.kd_xy, gains.kd_xy, gains.kd_z])
    B_inv = np.array(g.B_inv)

    def baseline():
        for q, w, q_d, w_d, dw_d, f in cases:
            numpy_step(q, w, q_d, w_d, dw_d, kp, kd, J, B_inv, g.u_min, g.u_max, g.arm_length, g.kappa, f)

    # the two implementations agree
    for q, w, q_d, w_d, dw_d, f in cases[:200]:
        tau = tilt_prioritized_terms(q, w, q_d, w_d, dw_d, gains, J).tau
        a = alloc(f, *tau)
        tau_np, u_np = numpy_step(q, w, q_d, w_d, dw_d, kp, kd, J, B_inv, g.u_min, g.u_max, g.arm_length, g.kappa, f)
        assert np.allclose(tau, tau_np, atol=1e-9) and np.allclose(a.u, u_np, atol=1e-9)

    ctl = Controller(cfg)
    states = [VehicleState(0.0, (0.1, -0.2, 1.0), (0.3, 0.0, 0.1), q, w) for q, w, *_ in cases]
    ref = Reference((2.0, 0.0, 1.5), yaw=math.radians(135.0))

    def controller():
        for s in states:
            ctl.step(s, ref)

    def best(fn, repeats=7):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
        return min(times) / n * 1e6

    us = best(ours)
    np_us = best(baseline, repeats=3)
    ctl_us = best(controller)
    print(
        json.dumps(
            {
                "us_per_step": round(us, 3),
                "numpy_us_per_step": round(np_us, 3),
                "speedup": round(np_us / us, 1),
                "controller_us_per_step": round(ctl_us, 3),
            }
        )
    )


if __name__ == "__main__":
    main()
