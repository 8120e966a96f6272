"""PX4's multicopter land detector (``land_detector`` module, MulticopterLandDetector), reduced to what decides
``landed`` and so the commander's auto-disarm.

Three stages, each needing the one before to have held for LNDMC_TRIG_TIME / 3 (x3 when a distance sensor is
observable); any stage drops at once when its conditions fail:

1. ground contact: low throttle (<= MPC_THR_MIN + 0.3 (hover - MPC_THR_MIN)), no vertical movement
   (|vz| <= LNDMC_Z_VEL_MAX, x2.5 once maybe landed), no horizontal movement (<= LNDMC_XY_VEL_MAX), close to the
   ground *or the check skipped* (no valid distance to the ground), and in PX4's own altitude-controlled modes a
   commanded descent;
2. maybe landed: ground contact held, minimal throttle (in modes without climb-rate control MPC_MANTHR_MIN +
   0.01, else MPC_THR_MIN + 0.1 (hover - MPC_THR_MIN)), no roll/pitch rotation above LNDMC_ROT_MAX (x2.5 once
   maybe landed);
3. landed: maybe landed held.

Disarmed, every stage is true. The throttle it reads is the collective thrust of ``vehicle_thrust_setpoint``
(-z, normalized). In OFFBOARD with ``direct_actuator`` PX4's rate loop and allocator are off, so nobody inside PX4
publishes that topic: the detector reads the last one an offboard client sent, or zero. Without a distance
sensor (EKF2_RNG_CTRL = 0, most vehicles) a controller sending only ``actuator_motors`` therefore makes PX4 see
"low throttle, not moving" while it hovers: PX4 main declared landing at 1.83 m and disarmed in the air. With a
valid distance to the ground above 1 m (DIST_FROM_GROUND_THRESHOLD) the close-to-ground check fails and nothing
happens. Publishing ``vehicle_thrust_setpoint`` with the collective thrust beside the motors avoids it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "DIST_FROM_GROUND_THRESHOLD",
    "LAND_DETECTORS",
    "LandDetector",
    "LandDetectorInput",
    "LandDetectorParams",
    "LandState",
]

DIST_FROM_GROUND_THRESHOLD = 1.0
"""[m] PX4: closer to the ground than this (by a valid distance sensor) counts as close to the ground."""
LAND_DETECTORS = ("px4", "contact")
"""What a SITL commander may take for landed: PX4's land detector, or the vehicle's ground contact."""


@dataclass(frozen=True)
class LandDetectorParams:
    """PX4's defaults."""

    trig_time: float = 1.0
    """[s] LNDMC_TRIG_TIME: all three stages when their conditions hold throughout."""
    z_vel_max: float = 0.25
    """[m/s] LNDMC_Z_VEL_MAX."""
    xy_vel_max: float = 1.5
    """[m/s] LNDMC_XY_VEL_MAX."""
    rot_max: float = math.radians(20.0)
    """[rad/s] LNDMC_ROT_MAX."""
    thr_min: float = 0.12
    """MPC_THR_MIN."""
    manual_thr_min: float = 0.08
    """MPC_MANTHR_MIN."""


@dataclass(frozen=True)
class LandDetectorInput:
    """One sample of what the detector reads (NED velocities)."""

    armed: bool
    throttle: float
    """Collective thrust [0, 1] of the last vehicle_thrust_setpoint (-z)."""
    hover_throttle: float
    """MPC_THR_HOVER (or the hover-thrust estimate)."""
    vz: float
    """[m/s] down."""
    v_xy: float
    """[m/s] horizontal speed."""
    rate_xy: float
    """[rad/s] norm of the roll and pitch rates."""
    dist_bottom: float | None
    """[m] a valid distance to the ground, or None (no distance sensor: the close-to-ground check is skipped)."""
    climb_rate_control: bool = False
    """PX4's own altitude / position control runs (its modes); False in OFFBOARD without position set points."""
    descending: bool = False
    """A descent is commanded (only read with ``climb_rate_control``)."""


@dataclass(frozen=True)
class LandState:
    """The detector's verdict and the flags vehicle_land_detected carries."""

    ground_contact: bool
    maybe_landed: bool
    landed: bool
    has_low_throttle: bool
    vertical_movement: bool
    horizontal_movement: bool
    rotational_movement: bool
    close_to_ground_or_skipped_check: bool
    in_descend: bool


class _Hysteresis:
    """False -> True only after the condition held ``delay`` [s]; True -> False at once."""

    def __init__(self) -> None:
        self.state = True  # PX4 starts landed
        self._since: float | None = None

    def update(self, condition: bool, now: float, delay: float) -> bool:
        if not condition:
            self.state, self._since = False, None
        elif not self.state:
            if self._since is None:
                self._since = now
            if now - self._since >= delay:
                self.state = True
        return self.state


class LandDetector:
    """Feed :meth:`update` every control step; it returns the stages as PX4 would publish them."""

    def __init__(self, params: LandDetectorParams | None = None, distance_sensor: bool = False) -> None:
        self.params = params or LandDetectorParams()
        self.distance_sensor = distance_sensor
        """A distance to the ground is observable (EKF2_RNG_CTRL on): PX4 triples the stage times then."""
        self._ground = _Hysteresis()
        self._maybe = _Hysteresis()
        self._landed = _Hysteresis()
        self.state = LandState(True, True, True, True, False, False, False, True, False)

    @property
    def landed(self) -> bool:
        return self._landed.state

    def update(self, now: float, x: LandDetectorInput) -> LandState:
        p = self.params
        delay = p.trig_time / 3.0 * (3.0 if self.distance_sensor else 1.0)
        maybe_before = self._maybe.state
        widen = 2.5 if maybe_before else 1.0
        vertical = abs(x.vz) > p.z_vel_max * widen
        horizontal = x.v_xy > p.xy_vel_max
        low = x.throttle <= p.thr_min + (x.hover_throttle - p.thr_min) * 0.3
        in_descend = x.climb_rate_control and x.descending
        contact = low
        if x.climb_rate_control and not maybe_before and not self._landed.state:
            contact = contact and in_descend
        if x.dist_bottom is None:
            close = True  # no distance to the ground: the check is skipped
        else:
            close = x.dist_bottom < DIST_FROM_GROUND_THRESHOLD
        rotating = x.rate_xy > p.rot_max * widen
        if not x.armed:
            ground = maybe = landed = True
            self._ground.state = self._maybe.state = self._landed.state = True
        else:
            ground_now = close and contact and not horizontal and not vertical
            ground = self._ground.update(ground_now, now, delay)
            if x.climb_rate_control:
                minimal = p.thr_min + (x.hover_throttle - p.thr_min) * 0.1
            else:
                minimal = p.manual_thr_min + 0.01
            maybe = self._maybe.update(x.throttle <= minimal and not rotating and ground, now, delay)
            landed = self._landed.update(maybe, now, delay)
        self.state = LandState(ground, maybe, landed, low, vertical, horizontal, rotating, close, in_descend)
        return self.state
