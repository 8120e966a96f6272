"""The shared closed loop of the experiments: the pure core (:class:`tiltlink.control.controller.Controller`) against a
plant, one control step per physics step (1 kHz by default), everything recorded in a :class:`Trace`.

Two plants:

* :func:`run_vehicle` — the SITL's rigid-body model (:class:`sitl.dynamics.Vehicle`: RK4 of (10)-(12), rotor
  lag from the vehicle file, commands clamped to [u_min, u_max]); the controller's rotor thrusts u are the input.
* :func:`run_attitude` — the attitude equations (11)-(12) alone, integrated by RK4 with the controller's desired
  body torque applied directly (:func:`tiltlink.control.batch.rk4_attitude`). Used for Fig. 4/5, where the paper
  turns saturation off: there the demanded roll/pitch torque (about 1.6 N m) needs negative rotor thrusts,
  which the SITL (rightly) refuses, so the torque is integrated without rotors at all.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tiltlink.control import quat
from tiltlink.control.batch import rk4_attitude
from tiltlink.control.config import VehicleConfig
from tiltlink.control.controller import Controller, ControllerOptions, ControlOutput, VehicleState
from tiltlink.control.reference import Reference

DT = 1e-3  # [s] control and physics step (1 kHz, Sec. VI-A)


@dataclass
class Trace:
    """One closed-loop run, sampled every control step. Angles in [rad], SI units otherwise."""

    name: str
    t: np.ndarray  # (n,) [s]
    p: np.ndarray  # (n, 3) [m]
    v: np.ndarray  # (n, 3) [m/s]
    q: np.ndarray  # (n, 4)
    w: np.ndarray  # (n, 3) [rad/s] body
    p_ref: np.ndarray  # (n, 3) [m]
    q_d: np.ndarray  # (n, 4)
    w_d: np.ndarray  # (n, 3) [rad/s] in B_d
    v_des: np.ndarray  # (n, 4) desired (f, τ) [N, N m]
    v_app: np.ndarray  # (n, 4) applied (f̂, τ̂)
    u: np.ndarray  # (n, 4) [N] commanded rotor thrusts
    flags: np.ndarray  # (n, 3) bool: tilt, thrust, yaw limited
    red_err: np.ndarray  # (n,) [rad] reduced-attitude error angle
    yaw_err: np.ndarray  # (n,) [rad] yaw error angle
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else DT


class TraceLog:
    """Preallocated per-step storage filled by the loops below."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.t = np.zeros(n)
        self.p = np.zeros((n, 3))
        self.v = np.zeros((n, 3))
        self.q = np.zeros((n, 4))
        self.w = np.zeros((n, 3))
        self.p_ref = np.zeros((n, 3))
        self.q_d = np.zeros((n, 4))
        self.w_d = np.zeros((n, 3))
        self.v_des = np.zeros((n, 4))
        self.v_app = np.zeros((n, 4))
        self.u = np.zeros((n, 4))
        self.flags = np.zeros((n, 3), dtype=bool)
        self.red = np.zeros(n)
        self.yaw = np.zeros(n)

    def put(self, i: int, s: VehicleState, ref: Reference, out: ControlOutput) -> None:
        self.t[i] = s.t
        self.p[i] = s.p
        self.v[i] = s.v
        self.q[i] = s.q
        self.w[i] = s.w
        self.p_ref[i] = ref.p
        self.q_d[i] = out.q_d
        self.w_d[i] = out.w_d
        self.v_des[i] = (out.f_des, *out.tau_des)
        self.v_app[i] = (out.f, *out.tau)
        self.u[i] = out.u
        self.flags[i] = (out.tilt_limited, out.thrust_limited, out.yaw_limited)
        self.red[i] = out.red_err
        self.yaw[i] = out.yaw_err

    def trace(self, name: str, meta: dict[str, Any]) -> Trace:
        return Trace(
            name, self.t, self.p, self.v, self.q, self.w, self.p_ref, self.q_d, self.w_d, self.v_des, self.v_app,
            self.u, self.flags, self.red, self.yaw, meta,
        )  # fmt: skip


def plant_params(params: Any, *, rotor_lag: float | None = None, inertia_scale: float = 1.0) -> Any:
    """The SITL vehicle parameters with a rotor lag [s] and an inertia error (J × ``inertia_scale``) applied."""
    changes: dict[str, Any] = {}
    if rotor_lag is not None:
        changes["time_constant"] = rotor_lag
    if inertia_scale != 1.0:
        changes["inertia"] = tuple(inertia_scale * j for j in params.inertia)
    return dataclasses.replace(params, **changes) if changes else params


def run_vehicle(
    name: str,
    config: VehicleConfig,
    params: Any,
    options: ControllerOptions,
    reference: Callable[[float], Reference],
    duration: float,
    start: tuple[tuple[float, float, float], float],
    dt: float = DT,
) -> Trace:
    """Closed loop against the SITL's :class:`sitl.dynamics.Vehicle`, from hover at ``start`` (position, yaw).

    ``params`` are the SITL's :class:`sitl.config.VehicleParams` (possibly changed by :func:`plant_params`): the
    plant may differ from the controller's ``config`` (the "realistic model").
    """
    from sitl.dynamics import State, Vehicle

    ctrl = Controller(config, options)
    p0, yaw0 = start
    hover_u = params.mass * params.gravity / params.n_rotors
    veh = Vehicle(params, State(p=np.array(p0), q=np.array(quat.from_yaw(yaw0)), u=np.full(params.n_rotors, hover_u)))
    n = round(duration / dt) + 1
    log = TraceLog(n)
    integral = None  # the position integrator when options.position_integral
    for i in range(n):
        st = veh.state
        s = VehicleState(i * dt, tuple(st.p), tuple(st.v), tuple(st.q), tuple(st.w))  # type: ignore[arg-type]
        ref = reference(s.t)
        out = ctrl.step(s, ref, integral)
        integral = out.integral
        log.put(i, s, ref, out)
        veh.advance(out.u, dt)
    meta = {"plant": "sitl.dynamics.Vehicle", "options": dataclasses.asdict(options), "dt": dt,
            "rotor_lag_s": params.time_constant, "plant_inertia": list(params.inertia)}  # fmt: skip
    return log.trace(name, meta)


def run_attitude(
    name: str,
    config: VehicleConfig,
    options: ControllerOptions,
    q0: quat.Quat,
    q_d: quat.Quat,
    duration: float,
    dt: float = DT,
) -> Trace:
    """From rest at attitude ``q0`` to rest at ``q_d``: (11)-(12) driven by the controller's desired torque.

    The thrust channel is irrelevant here (hover thrust is passed as the collective thrust) and the position
    stays at the origin; ``options.yaw_torque_zero`` zeroes τz as in Fig. 5.
    """
    ctrl = Controller(config, options)
    ref = Reference((0.0, 0.0, 0.0), q_d=q_d, f=config.hover_thrust)
    q = np.array([q0], dtype=float)
    w = np.zeros((1, 3))
    n = round(duration / dt) + 1
    log = TraceLog(n)
    zero = (0.0, 0.0, 0.0)
    for i in range(n):
        s = VehicleState(i * dt, zero, zero, tuple(q[0]), tuple(w[0]))  # type: ignore[arg-type]
        out = ctrl.step(s, ref)
        log.put(i, s, ref, out)
        q, w = rk4_attitude(q, w, np.array([out.tau]), config.inertia, dt)
    meta = {"plant": "attitude (11)-(12), torque applied directly", "options": dataclasses.asdict(options), "dt": dt}
    return log.trace(name, meta)


# --- metrics ---------------------------------------------------------------------------------------------------
def time_below(t: np.ndarray, x: np.ndarray, threshold: float) -> float:
    """The time [s] after which ``x`` stays below ``threshold`` (0 if always; inf if it ends above)."""
    above = np.nonzero(x >= threshold)[0]
    if len(above) == 0:
        return 0.0
    last = int(above[-1])
    return math.inf if last == len(x) - 1 else float(t[last + 1])


def active_time(trace: Trace, column: int) -> float:
    """Total time [s] an allocation stage (0 tilt, 1 thrust, 2 yaw) constrained its input."""
    return float(np.count_nonzero(trace.flags[:, column]) * trace.dt)


def claim(text: str, value: float, passed: bool) -> dict[str, Any]:
    """A claim as data: ``{"claim": text, "value": number, "pass": bool}``."""
    return {"claim": text, "value": float(value), "pass": bool(passed)}


# --- recording -------------------------------------------------------------------------------------------------
def record(traces: list[Trace], directory: Path, experiment: str, config: VehicleConfig, every: int = 5) -> list[Path]:
    """Write one MCAP per case (``DIR/EXPERIMENT-CASE.mcap``) on the standard tiltlink topics, every ``every``-th
    step (200 Hz at 1 kHz). Returns the paths."""
    from tiltlink.log.recorder import Recorder

    paths = []
    for tr in traces:
        path = directory / f"{experiment}-{tr.name}.mcap"
        meta = {"experiment": experiment, "case": tr.name, "config": config.text, **tr.meta}
        with Recorder(path, meta, fsync_interval_s=0.0) as rec:
            for i in range(0, len(tr.t), every):
                t = float(tr.t[i])
                t_ns = round(t * 1e9)
                p, q = tr.p[i].tolist(), tr.q[i].tolist()
                rec.log("/tiltlink/state", t_ns, {"t": t, "p": p, "v": tr.v[i].tolist(), "q": q, "w": tr.w[i].tolist()})
                rec.log("/tiltlink/reference", t_ns, {
                    "t": t, "phase": "scenario", "p": tr.p_ref[i].tolist(), "v": [0.0, 0.0, 0.0],
                    "a": [0.0, 0.0, 0.0], "yaw": 0.0, "q_d": tr.q_d[i].tolist(), "w_d": tr.w_d[i].tolist(),
                    "dw_d": [0.0, 0.0, 0.0]})  # fmt: skip
                e = tr.p_ref[i] - tr.p[i]
                rec.log("/tiltlink/errors", t_ns, {
                    "t": t, "red_deg": math.degrees(tr.red_err[i]), "yaw_deg": math.degrees(tr.yaw_err[i]),
                    "pos": e.tolist(), "pos_norm": float(np.linalg.norm(e))})  # fmt: skip
                fl = tr.flags[i]
                rec.log("/tiltlink/control", t_ns, {
                    "t": t, "v_des": tr.v_des[i].tolist(), "v_applied": tr.v_app[i].tolist(),
                    "u": tr.u[i].tolist(), "commands": tr.u[i].tolist(), "tilt_limited": bool(fl[0]),
                    "thrust_limited": bool(fl[1]), "yaw_limited": bool(fl[2])})  # fmt: skip
                rec.pose(t_ns, p, q, tr.q_d[i].tolist(), tr.p_ref[i].tolist())
        paths.append(path)
    return paths
