"""The step and its hold under an erring state estimate: the position loop with and without integral action.

A replay of what real PX4 flights showed (SIH quad-x): the estimator reported the still vehicle moving at
+0.22 m/s along x and put its thrust axis 0.95° off, and the paper's PD position loop (48) balanced those errors
with a constant position error. Here the same errors, held constant, sit between the SITL's rigid body
(:class:`sitl.dynamics.Vehicle`, with the config's rotor lag and drag) and the pure controller, which sees
``v + b`` and an attitude tilted by ``δθ`` about the inertial y axis (both pushing the vehicle short of the step,
as on the flights); the position estimate is the true one. The flight is a real mission: take off (2 s),
settle (1 s), the 2 m x step with the 0 -> 135° yaw step, an 8 s hold.

Cases (:data:`CASES`): ``off`` (the paper's PD), ``baseline`` (T_i = 2 s integrating while |e| < 0.5 m,
clamped at ±0.5 m, nothing else), ``baseline_no_gate`` (the same integrating always), ``ours`` (the defaults
of :class:`tiltlink.control.position_integral.IntegralGains`: velocity-bias observer + speed-gated integral).
Each runs with the errors and with a perfect state. Numbers in truth, measured from the step: the offset
x_d - x at 7 s, the overshoot beyond the set point, the time to 95 % of the step, the hold's mean |e| over its
last 2 s, max |y|, and the time after which the yaw stays within 5°.

``python -m tiltlink.experiments.step_hold [--config NAME]`` prints the table as Markdown
(``docs/results/step-hold.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tiltlink.control import quat
from tiltlink.control.config import VehicleConfig
from tiltlink.control.controller import Controller, ControllerOptions, PositionIntegral, VehicleState
from tiltlink.control.mission import Mission
from tiltlink.control.position_integral import IntegralGains
from tiltlink.control.quat import Vec3
from tiltlink.control.scenarios import Step
from tiltlink.experiments.common import load
from tiltlink.experiments.runner import time_below

__all__ = ["CASES", "EstimatorError", "StepHold", "fly_step", "main", "table"]

DT = 1e-3  # [s] control and physics step
HOLD = 8.0  # [s] after the step
BASELINE = IntegralGains(time=2.0, zone=0.5, limit=0.5, speed=math.inf, lead=0.0, bias_time=0.0)
CASES: dict[str, IntegralGains | None] = {
    "off": None,
    "baseline": BASELINE,
    "baseline_no_gate": dataclasses.replace(BASELINE, zone=math.inf),
    "ours": IntegralGains(),
}


@dataclass(frozen=True)
class EstimatorError:
    """Constant errors of the state estimate: a velocity bias [m/s] (inertial) and a tilt of the attitude
    [deg] about the inertial y axis."""

    velocity_bias: Vec3 = (0.22, 0.0, 0.0)
    tilt_deg: float = 0.95

    def estimate(self, t: float, p: Vec3, v: Vec3, q: quat.Quat, w: Vec3) -> VehicleState:
        b = self.velocity_bias
        tilt = quat.from_axis_angle((0.0, 1.0, 0.0), math.radians(self.tilt_deg))
        return VehicleState(t, p, (v[0] + b[0], v[1] + b[1], v[2] + b[2]), quat.hamilton_mul(tilt, q), w)


PERFECT = EstimatorError((0.0, 0.0, 0.0), 0.0)


@dataclass(frozen=True)
class StepHold:
    """One case's numbers (truth, from the step): [m], [s]."""

    offset_7s: float
    overshoot: float
    t95: float
    hold_error: float
    max_y: float
    yaw_settle: float


def fly_step(
    config: VehicleConfig, params: object, gains: IntegralGains | None, error: EstimatorError, hold: float = HOLD
) -> StepHold:
    """Fly the mission with ``gains`` (None: no integral) against the plant, the controller seeing ``error``;
    ``hold`` [s] after the step (the offset "at 7 s" is the last one's when the hold is shorter)."""
    from sitl.dynamics import Vehicle

    if gains is not None:
        config = dataclasses.replace(config, position=dataclasses.replace(config.position, integral=gains))
    ctrl = Controller(config, ControllerOptions(position_integral=gains is not None))
    step = Step(dx=2.0, yaw_deg=135.0, duration=hold)
    mission = Mission(step)
    veh = Vehicle(params)  # type: ignore[arg-type]
    n = round((mission.t_scenario + hold) / DT)
    integ: PositionIntegral | None = None
    t_arr, x, y, yaw = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n):
        t = k * DT
        s = veh.values
        p, v, q, w = s[0:3], s[3:6], s[6:10], s[10:13]
        out = ctrl.step(error.estimate(t, p, v, q, w), mission.reference(t), integ)  # type: ignore[arg-type]
        integ = out.integral
        t_arr[k], x[k], y[k], yaw[k] = t, p[0], p[1], quat.yaw_of(q)  # type: ignore[arg-type]
        veh.advance(out.u, DT)
    after = t_arr >= mission.t_scenario
    ts, xs, ys = t_arr[after] - mission.t_scenario, x[after], y[after]
    x0, x_d = step.origin[0], step.origin[0] + step.dx
    reached = np.nonzero(xs - x0 >= 0.95 * step.dx)[0]
    yaw_err = np.degrees(np.abs(np.angle(np.exp(1j * (yaw[after] - math.radians(step.yaw_deg))))))
    return StepHold(
        offset_7s=float(x_d - xs[min(int(np.searchsorted(ts, 7.0)), len(xs) - 1)]),
        overshoot=max(0.0, float(xs.max() - x_d)),
        t95=float(ts[reached[0]]) if len(reached) else math.inf,
        hold_error=float(np.mean(np.abs(x_d - xs[ts >= hold - 2.0]))),
        max_y=float(np.abs(ys).max()),
        yaw_settle=time_below(ts, yaw_err, 5.0),
    )


def table(config: str | None = "sih_quadx") -> dict[str, dict[str, StepHold]]:
    """Every case of :data:`CASES`, with the flights' errors and with a perfect state."""
    cfg, params = load(config)
    return {
        name: {"errors": fly_step(cfg, params, g, EstimatorError()), "perfect": fly_step(cfg, params, g, PERFECT)}
        for name, g in CASES.items()
    }


def markdown(rows: dict[str, dict[str, StepHold]]) -> str:
    head = (
        "| case | state | offset at 7 s [m] | overshoot [m] | 95 % at [s] | hold mean abs(e) [m] | max abs(y) [m] "
        "| yaw within 5° after [s] |\n|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {name} | {state} | {r.offset_7s:+.3f} | {r.overshoot:.3f} | {r.t95:.2f} | {r.hold_error:.3f} "
        f"| {r.max_y:.3f} | {r.yaw_settle:.2f} |"
        for name, by in rows.items()
        for state, r in by.items()
    ]
    return head + "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tiltlink.experiments.step_hold", description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="sih_quadx", help="vehicle file or bundled config name")
    args = ap.parse_args(argv)
    cfg, _ = load(args.config)
    sys.stdout.write(f"### {cfg.name}\n\n`python -m tiltlink.experiments.step_hold --config {args.config}`\n\n")
    sys.stdout.write(markdown(table(args.config)) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
