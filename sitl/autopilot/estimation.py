"""The autopilot role's estimator and truth-log options, shared by its three links (MAVLink, Zenoh, XRCE):
``--estimator px4|ideal`` (default px4: PX4's EKF2 errors on SIH, sitl.estimator), ``--seed N`` (the errors'
seed; default the vehicle file's [sim] seed), ``--truth-log FILE`` and ``--truth-rate HZ`` (sitl.truth_log)."""

from __future__ import annotations

import argparse

from sitl.autopilot.core import AutopilotCore
from sitl.estimator import ESTIMATORS, estimator_params
from sitl.truth_log import TruthLog

__all__ = ["add_estimator_arguments", "attach_estimator"]


def add_estimator_arguments(ap: argparse.ArgumentParser) -> None:
    g = ap.add_argument_group("state estimate (all links)")
    g.add_argument(
        "--estimator", choices=ESTIMATORS, default="px4",
        help="what the telemetry and PX4's own controllers see: px4 = the truth with PX4's EKF2 errors on SIH "
        "(a velocity bias of ~0.2 m/s, ~1 deg of tilt, IMU noise; the default), ideal = the true state",
    )  # fmt: skip
    g.add_argument("--seed", type=int, help="seed of the estimator's errors (default: the vehicle file's [sim] seed)")
    g.add_argument("--truth-log", metavar="FILE", help="write the true state and the estimate to FILE (CSV)")
    g.add_argument("--truth-rate", type=float, default=100.0, metavar="HZ", help="rows per simulated second (100)")


def attach_estimator(core: AutopilotCore, args: argparse.Namespace) -> TruthLog | None:
    """Give ``core`` the estimator ``args`` name and open its truth log; returns the log (the caller closes it)."""
    seed = core.params.sim.seed if args.seed is None else args.seed
    core.use_estimator(estimator_params(args.estimator), seed)
    if args.truth_log is None:
        return None
    core.truth_log = TruthLog.open(args.truth_log, args.truth_rate)
    core.truth_log.write(core.t, core.vehicle.state, core.estimate)
    return core.truth_log
