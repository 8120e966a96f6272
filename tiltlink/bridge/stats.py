"""What happened during a flight, for the summary: counts, errors [deg, m], saturation, timing [s]."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from tiltlink.control.controller import ControlOutput
from tiltlink.control.quat import Vec3
from tiltlink.log.stats import Quantiles


def _us(x: float | None) -> float | None:
    """Seconds -> microseconds, 0.1 us resolution (None stays None)."""
    return None if x is None else round(x * 1e6, 1)


def _num(x: float, digits: int) -> float | None:
    return round(x, digits) if math.isfinite(x) else None


@dataclass
class FlightStats:
    """What happened, for the summary: counts, errors [deg, m], saturation, timing [s]."""

    cycles: int = 0
    control_cycles: int = 0
    held: int = 0
    tilt_limited: int = 0
    thrust_limited: int = 0
    yaw_limited: int = 0
    late: int = 0  # control cycles more than one period late (timer behind, or latency > period)
    reconnects: int = 0  # --reconnect: losses of control survived (or waited out)
    skipped: int = 0  # attitude samples that got no cycle of their own (a newer one came in the same batch)
    skipped_deadlines: int = 0  # real time: timer deadlines that passed without a cycle of their own (late cycles)
    max_red_deg: float = 0.0
    max_yaw_deg: float = 0.0
    final_pos_err: float = math.nan
    final_red_deg: float = math.nan
    final_yaw_deg: float = math.nan
    flight_time: float = 0.0  # [s] of the flight clock from arming to the end of the mission
    flight_wall_time: float = 0.0  # [s] of wall clock over the same span
    wall_time: float = 0.0  # [s] of wall clock of the whole run (connect, handshake, flight, disarm)
    compute: Quantiles = field(default_factory=Quantiles)  # [s] Controller.step
    latency: Quantiles = field(default_factory=Quantiles)  # [s] telemetry batch in -> send() returned
    to_send: Quantiles = field(default_factory=Quantiles)  # [s] telemetry batch in -> send() called
    last_compute: float = 0.0  # [s] of the newest cycle

    def account(self, out: ControlOutput, p_err: Vec3, scenario: bool) -> None:
        """Count one control cycle: saturation flags; errors while the scenario runs (``p_err`` [m])."""
        self.control_cycles += 1
        self.tilt_limited += out.tilt_limited
        self.thrust_limited += out.thrust_limited
        self.yaw_limited += out.yaw_limited
        if scenario:
            red, yaw = math.degrees(out.red_err), math.degrees(out.yaw_err)
            self.max_red_deg = max(self.max_red_deg, red)
            self.max_yaw_deg = max(self.max_yaw_deg, abs(yaw))
            self.final_pos_err = math.sqrt(p_err[0] * p_err[0] + p_err[1] * p_err[1] + p_err[2] * p_err[2])
            self.final_red_deg, self.final_yaw_deg = red, yaw

    def summary(self) -> dict[str, Any]:
        c = self.compute
        lat = self.latency
        pre = self.to_send
        n = max(1, self.control_cycles)
        return {
            "cycles": self.cycles,
            "control_cycles": self.control_cycles,
            "held_cycles": self.held,
            "flight_time_s": round(self.flight_time, 3),
            "wall_time_s": round(self.wall_time, 3),
            "flight_wall_time_s": round(self.flight_wall_time, 3),
            "realtime_factor": round(self.flight_time / self.flight_wall_time, 2)
            if self.flight_wall_time > 0
            else None,
            "max_reduced_err_deg": round(self.max_red_deg, 2),
            "max_yaw_err_deg": round(self.max_yaw_deg, 2),
            "final_pos_err_m": _num(self.final_pos_err, 4),
            "final_reduced_err_deg": _num(self.final_red_deg, 3),
            "final_yaw_err_deg": _num(self.final_yaw_deg, 3),
            "tilt_limited_fraction": round(self.tilt_limited / n, 4),
            "thrust_limited_fraction": round(self.thrust_limited / n, 4),
            "yaw_limited_fraction": round(self.yaw_limited / n, 4),
            "compute_us_p50": _us(c.percentile(50)),
            "compute_us_p99": _us(c.percentile(99)),
            "latency_us_p50": _us(lat.percentile(50)),
            "latency_us_p99": _us(lat.percentile(99)),
            "to_send_us_p50": _us(pre.percentile(50)),
            "to_send_us_p99": _us(pre.percentile(99)),
            "late_fraction": round(self.late / max(1, self.control_cycles), 5),
            "skipped_telemetry": self.skipped,
            "skipped_deadlines": self.skipped_deadlines,
            "reconnects": self.reconnects,
        }


__all__ = ["FlightStats", "Quantiles"]
