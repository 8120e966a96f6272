"""A simulated flight battery for the ground-station streams (BATTERY_STATUS, SYS_STATUS): it drains slowly
with thrust, sampled when a battery message is sent (no per-physics-step cost).

PX4's SIH reported one cell entry of 16200 mV (the pack voltage, 4S), current -1 (not measured) and 100 % at
rest (px4-observed.md). Here the charge falls by ``rel_thrust * dt / full_thrust_endurance`` (about 20 min at
a hover's ~0.5), and the voltage falls linearly from 16.2 V (full) to 14.0 V (empty). Nothing acts on the
vehicle (no low-battery failsafe).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Battery"]


@dataclass
class Battery:
    """Charge [0..1] integrated from the mean relative rotor thrust, sample and hold between updates."""

    full_mv: float = 16200.0
    """[mV] pack voltage at full charge."""
    empty_mv: float = 14000.0
    """[mV] pack voltage at zero charge."""
    full_thrust_endurance: float = 600.0
    """[s] how long the charge lasts at full thrust on every rotor."""
    charge: float = 1.0
    _t: float = 0.0
    _rel: float = 0.0

    def update(self, t: float, rel_thrust: float) -> None:
        """Advance to simulated time ``t`` [s]; ``rel_thrust`` [0..1] is the load from now on."""
        if t > self._t:
            self.charge = max(0.0, self.charge - self._rel * (t - self._t) / self.full_thrust_endurance)
            self._t = t
        self._rel = min(max(rel_thrust, 0.0), 1.0)

    @property
    def voltage_mv(self) -> int:
        return round(self.empty_mv + (self.full_mv - self.empty_mv) * self.charge)

    @property
    def remaining_pct(self) -> int:
        return round(100.0 * self.charge)
