"""Fly the paper's 2 m / 135 deg step through ``python -m sitl autopilot --lockstep`` with its PX4-like estimator
on, and read the vehicle's TRUE trajectory back from the SITL's truth log (``--truth-log``), so a test judges the
vehicle, not the estimate the bridge flew on.

``fly_step(tmp_path, ...)`` returns a :class:`StepFlight`: the bridge's stats, the truth log, and the times that
place the step in the SITL's clock (lockstep: the bridge's flight clock is the SITL's simulated time). The SITL
is stopped by its PID even when the flight fails.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sitl.truth_log import TruthTrajectory, read_truth_log
from tests.harness.paths import CONFIGS
from tiltlink.bridge import Bridge, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link

SIH = CONFIGS / "sih_quadx.toml"
RATE = 250.0
STEP_DX = 2.0
"""[m] the step along x (Sec. VI-B1)."""
YAW_DEG = 135.0


@dataclass(frozen=True)
class StepFlight:
    """One step flight, judged on the truth."""

    stats: Any
    """The bridge's FlightStats (in the estimate's frame, as the bridge saw it)."""
    truth: TruthTrajectory
    t_arm: float
    """[s] SITL time at arming (mission time zero)."""
    t_step: float
    """[s] SITL time at which the step's set point jumps."""
    t_hold_end: float
    """[s] SITL time at the end of the step scenario (the return phase and the landing follow)."""

    def at(self, t: float) -> np.ndarray:
        """True position [m] at SITL time ``t`` (linear interpolation per axis)."""
        tr = self.truth
        return np.array([np.interp(t, tr.t, tr.p[:, i]) for i in range(3)])

    def true_step(self) -> tuple[np.ndarray, np.ndarray]:
        """(SITL times from the step [s], true position relative to where the vehicle truly was at the step [m])
        over the step scenario."""
        tr = self.truth
        sel = (tr.t >= self.t_step) & (tr.t <= self.t_hold_end)
        return tr.t[sel] - self.t_step, tr.p[sel] - self.at(self.t_step)

    def true_yaw_deg(self) -> tuple[np.ndarray, np.ndarray]:
        """(times from the step [s], true yaw [deg]) over the step scenario."""
        tr = self.truth
        sel = (tr.t >= self.t_step) & (tr.t <= self.t_hold_end)
        q = tr.q[sel]
        yaw = np.degrees(np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2)))
        return tr.t[sel] - self.t_step, yaw

    def final_offset(self, window: float = 0.5) -> float:
        """[m] mean true x over the last ``window`` s of the hold, minus the 2 m the step asked for (negative:
        short of the target)."""
        t, rel = self.true_step()
        last = t >= t[-1] - window
        return float(np.mean(rel[last, 0]) - STEP_DX)


def fly_step(
    tmp_path: Path,
    output: str = "rates",
    estimator: str = "px4",
    seed: int = 0,
    hold: float = 8.0,
    extra_sitl: Sequence[str] = (),
    position_integral: bool = False,
) -> StepFlight:
    """Fly take-off, the step (held ``hold`` s), return and landing against the MAVLink autopilot in lockstep;
    ``position_integral``: the controller's integral action in (48) (``tiltlink run``'s default; off: the paper's
    PD loop)."""
    log = tmp_path / f"truth_{estimator}_{seed}_{'pi' if position_integral else 'pd'}.csv"
    peer = free_udp_port()
    argv = ["autopilot", "--config", str(SIH), "--port", "0", "--peer", f"127.0.0.1:{peer}", "--rate", f"{RATE:g}",
            "--lockstep", "--estimator", estimator, "--seed", str(seed), "--truth-log", str(log),
            *extra_sitl]  # fmt: skip
    if output == "torque-thrust":
        argv += ["--profile", "px4-1.13"]
    sitl = SitlProcess(argv)
    try:
        sitl.wait_ready()
        cfg = load_config(SIH)
        opts = BridgeOptions(output=output, connect=f"udpin:127.0.0.1:{peer}", rate=RATE, lockstep=True,
                             heartbeat_timeout=10.0)  # fmt: skip
        scenario = make_scenario("step", dx=STEP_DX, yaw_deg=YAW_DEG, duration=hold)
        mission = Mission(scenario, takeoff=1.5, settle=1.0, land=1.5)
        ctrl = Controller(cfg, ControllerOptions(position_integral=position_integral))
        bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), ctrl, mission, say=lambda s: None)
        stats = bridge.run()
        t_arm = bridge.t_arm
    finally:
        sitl.stop()
    assert t_arm is not None and math.isfinite(t_arm), "the bridge never armed"
    t_step = t_arm + mission.t_scenario
    return StepFlight(stats, read_truth_log(log), t_arm, t_step, t_step + hold)
