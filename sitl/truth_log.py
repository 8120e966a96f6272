"""The autopilot role's ground-truth log (``--truth-log FILE``): the vehicle's true state with the estimate it
reported beside it, so a test or a review judges the vehicle, not the estimate (PX4's ULog keeps
vehicle_local_position_groundtruth beside vehicle_local_position in the same way).

Format: CSV, one header line then one row per sample at ``--truth-rate`` Hz of simulated time (default 100):
``t`` [s] simulated time, then the true state ``x y z`` [m], ``vx vy vz`` [m/s], ``qw qx qy qz``, ``wx wy wz``
[rad/s], then the same 13 columns of the reported estimate prefixed ``est_``. Frames are the paper's (world x
north, y west, z up, origin at the start point; body x forward, y left, z up; q Hamilton body -> world), as in
tiltlink's own log, so a mission's reference compares directly. Rows are written line-buffered, so a log cut
short by a kill keeps every whole row.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass

import numpy as np

from sitl.dynamics import State

__all__ = ["COLUMNS", "STATE_COLUMNS", "TruthLog", "TruthTrajectory", "read_truth_log"]

STATE_COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "wx", "wy", "wz")
COLUMNS = ("t", *STATE_COLUMNS, *(f"est_{c}" for c in STATE_COLUMNS))


def _row(t: float, truth: State, estimate: State) -> str:
    vals = [t]
    for s in (truth, estimate):
        vals += [*s.p, *s.v, *s.q, *s.w]
    return ",".join(f"{float(x):.6g}" if i else f"{float(x):.6f}" for i, x in enumerate(vals)) + "\n"


class TruthLog:
    """Writes the rows to a text file; :meth:`due` says when the next one is wanted."""

    def __init__(self, file: io.TextIOBase, rate_hz: float = 100.0) -> None:
        if not (rate_hz > 0.0 and math.isfinite(rate_hz)):
            raise ValueError("the truth log's rate must be > 0")
        self.file = file
        self.interval = 1.0 / rate_hz
        self.next_t = 0.0
        self.rows = 0
        file.write(",".join(COLUMNS) + "\n")

    @classmethod
    def open(cls, path: str | os.PathLike[str], rate_hz: float = 100.0) -> TruthLog:
        """A new log at ``path`` (replaced if it exists), line-buffered."""
        return cls(open(path, "w", buffering=1, encoding="ascii"), rate_hz)

    def due(self, t: float) -> bool:
        return t + 1e-9 >= self.next_t

    def write(self, t: float, truth: State, estimate: State) -> None:
        """One row at simulated time ``t`` [s]; the next is due one interval later."""
        self.file.write(_row(t, truth, estimate))
        self.rows += 1
        self.next_t = max(self.next_t + self.interval, t + 0.5 * self.interval)

    def close(self) -> None:
        self.file.close()


@dataclass(frozen=True)
class TruthTrajectory:
    """A truth log read back: ``t`` (N,), and per state ``p`` (N, 3), ``v`` (N, 3), ``q`` (N, 4), ``w`` (N, 3)."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    w: np.ndarray
    est_p: np.ndarray
    est_v: np.ndarray
    est_q: np.ndarray
    est_w: np.ndarray


def read_truth_log(path: str | os.PathLike[str]) -> TruthTrajectory:
    """Read a ``--truth-log`` file (a last row cut short is skipped)."""
    with open(path, encoding="ascii", newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        if tuple(header) != COLUMNS:
            raise ValueError(f"{path}: not a truth log (header {header[:3]}...)")
        rows = [r for r in reader if len(r) == len(COLUMNS)]
    a = np.array(rows, dtype=float).reshape(-1, len(COLUMNS))
    return TruthTrajectory(
        t=a[:, 0], p=a[:, 1:4], v=a[:, 4:7], q=a[:, 7:11], w=a[:, 11:14],
        est_p=a[:, 14:17], est_v=a[:, 17:20], est_q=a[:, 20:24], est_w=a[:, 24:27],
    )  # fmt: skip
