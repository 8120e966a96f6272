"""tiltlink: a PX4/MAVLink offboard bridge for tilt-prioritized quadcopter attitude control.

Implements Brescianini & D'Andrea, "Tilt-Prioritized Quadcopter Attitude Control", IEEE TCST.
The pure core (quat, errors, laws, geometry, allocation, position, reference) uses the paper's frames:
inertial x/y/z with z up (north-west-up when converted from PX4), body x forward, y left, z up (thrust +z).
"""

__version__ = "0.1.0"
