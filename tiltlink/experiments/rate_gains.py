"""``rates`` mode through PX4's rate loop as it is (``keep``) and set to the law's K_d (``match``), against the
in-process simulation of law (21) on the same vehicle.

    python -m tiltlink.experiments.rate_gains [--config configs/sih_quadx.toml] [--json]

Flies the step (2 m along x, 0 -> 135 deg yaw) through the bridge against the SITL's PX4 role
(``python -m sitl autopilot``, lockstep, 250 Hz) twice, with ``--px4-rate-gains keep`` and ``match``, and the
same step in process (``runner.run_vehicle``: the controller's rotor thrusts straight into the SITL's rigid body,
1 kHz). The SITL reports the true state (``--estimator ideal``), as the paper flew on a motion-capture state: the
comparison is of the rate loops, not of an estimator's errors. Per run, from the step on: the time until the yaw
error is first below 5 deg [s], the yaw overshoot past 135 deg [deg], and the largest reduced-attitude (tilt)
error [deg].
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import VehicleConfig
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import Step
from tiltlink.data import CONFIGS_DIR
from tiltlink.experiments.common import load
from tiltlink.experiments.runner import run_vehicle
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link
from tiltlink.log import CycleRecord, NullRecorder

CONFIG = CONFIGS_DIR / "sih_quadx.toml"
RATE = 250.0
YAW_BAND_DEG = 5.0


def step_metrics(
    t: Sequence[float], yaw_deg: Sequence[float], red_deg: Sequence[float], target_deg: float
) -> dict[str, Any]:
    """From the step (t = 0) on: first time |yaw - target| < 5 deg [s] (None if never), overshoot past the target
    [deg] (0 when it never passes), max reduced-attitude error [deg]."""
    ts, yaw, red = np.asarray(t, float), np.asarray(yaw_deg, float), np.asarray(red_deg, float)
    keep = ts >= 0.0
    ts, yaw, red = ts[keep], yaw[keep], red[keep]
    err = np.abs(yaw - target_deg)
    inside = np.nonzero(err < YAW_BAND_DEG)[0]
    sign = math.copysign(1.0, target_deg)
    return {
        "t_yaw_5deg_s": float(ts[inside[0]]) if len(inside) else None,
        "yaw_overshoot_deg": max(0.0, float(np.max(sign * (yaw - target_deg)))),
        "max_reduced_err_deg": float(np.max(red)),
    }


def _unwrapped_yaw_deg(qs: Sequence[Sequence[float]]) -> np.ndarray:
    q = np.asarray(qs, float)
    return np.degrees(np.unwrap(2.0 * np.arctan2(q[:, 3], q[:, 0])))


class _Cycles(NullRecorder):
    """Keeps (flight time, yaw, reduced error) of each control cycle; nothing is written."""

    enabled = True

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[tuple[float, tuple[float, ...], float]] = []

    def cycle(self, cycle: CycleRecord) -> None:
        if cycle.phase == "scenario":  # state.t: the mission time since arming
            state = cycle.state
            self.rows.append((state.t, tuple(state.q), cycle.out.red_err))


def fly_through_sitl(config_path: Path, gains: str, step: Step, port: int | None = None) -> tuple[dict[str, Any], Any]:
    """One bridge flight (rates, lockstep) against a fresh SITL autopilot; returns (metrics, bridge)."""
    cfg, _ = load(config_path)
    peer = port or free_udp_port()
    sitl = SitlProcess(["autopilot", "--config", str(config_path), "--profile", "px4-1.14", "--port", "0",
                        "--peer", f"127.0.0.1:{peer}", "--rate", f"{RATE:g}", "--lockstep",
                        "--estimator", "ideal"])  # fmt: skip
    try:
        sitl.wait_ready()
        opts = BridgeOptions(output="rates", connect=f"udpin:127.0.0.1:{peer}", rate=RATE, lockstep=True,
                             px4_rate_gains=gains)  # fmt: skip
        mission = Mission(step, takeoff=1.5, settle=1.0, land=1.5)
        rec = _Cycles()
        bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), Controller(cfg), mission, recorder=rec,
                        say=lambda s: None)  # fmt: skip
        bridge.run()
    finally:
        sitl.stop()
    rows = rec.rows
    t = [r[0] - mission.t_scenario for r in rows]
    yaw = _unwrapped_yaw_deg([r[1] for r in rows])
    red = [math.degrees(r[2]) for r in rows]
    return step_metrics(t, yaw, red, step.yaw_deg), bridge


def in_process(config: VehicleConfig, params: Any, step: Step) -> dict[str, Any]:
    """The same step in process: law (21) + allocation, rotor thrusts into the SITL's rigid body (1 kHz)."""
    tr = run_vehicle("in-process", config, params, ControllerOptions(), step.reference, step.duration, step.start)
    return step_metrics(tr.t, _unwrapped_yaw_deg(tr.q), np.degrees(tr.red_err), step.yaw_deg)


def compare(config_path: Path = CONFIG) -> dict[str, dict[str, Any]]:
    cfg, params = load(config_path)
    step = Step(duration=5.0)
    out = {"in-process": in_process(cfg, params, step)}
    for gains in ("keep", "match"):
        out[gains] = fly_through_sitl(config_path, gains, step)[0]
    return out


def _fmt(x: float | None, f: str) -> str:
    return "never" if x is None else format(x, f)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tiltlink.experiments.rate_gains", description=__doc__.split("\n")[0])
    ap.add_argument("--config", type=Path, default=CONFIG)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = compare(args.config)
    if args.json:
        print(json.dumps(res))
        return 0
    print("| run | time to yaw < 5 deg | yaw overshoot | max reduced-attitude error |\n|---|---|---|---|")
    for name in ("keep", "match", "in-process"):
        m = res[name]
        print(f"| {name} | {_fmt(m['t_yaw_5deg_s'], '.2f')} s | {m['yaw_overshoot_deg']:.1f} deg | "
              f"{m['max_reduced_err_deg']:.1f} deg |")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
