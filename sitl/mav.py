"""The one place where the SITL makes pymavlink's process-global choices (MAVLink 2, `common` dialect).

Import ``mavutil`` and ``mavlink`` from here, never ``pymavlink.mavutil`` directly.
"""

import os

os.environ["MAVLINK20"] = "1"  # must be set before pymavlink.mavutil is first imported

from pymavlink import mavutil

mavutil.set_dialect("common")
mavlink = mavutil.mavlink

__all__ = ["mavlink", "mavutil"]
