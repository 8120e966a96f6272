"""The one place where tiltlink makes pymavlink's process-global choices: MAVLink 2, dialect ``common``.

Every tiltlink module imports ``mavutil`` and ``mavlink`` from here, never from ``pymavlink`` directly, so the
environment variable is always set before pymavlink's first import.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # must be set before pymavlink.mavutil is first imported

from pymavlink import mavutil

mavutil.set_dialect("common")
mavlink = mavutil.mavlink

#: PX4 custom_mode value of OFFBOARD (main mode 6 in bits 16-23, sub mode 0).
PX4_CUSTOM_MODE_OFFBOARD = 6 << 16
#: PX4 main mode number of OFFBOARD, as DO_SET_MODE param2.
PX4_MAIN_MODE_OFFBOARD = 6


def px4_main_mode(custom_mode: int) -> int:
    """PX4 main mode (1 MANUAL ... 6 OFFBOARD) from a HEARTBEAT custom_mode."""
    return (int(custom_mode) >> 16) & 0xFF


def new_parser(src_system: int = 255, src_component: int = 190) -> mavlink.MAVLink:
    """A MAVLink 2 encoder/decoder that writes nowhere (use ``pack`` and send the bytes yourself) [-]."""
    mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.robust_parsing = True
    return mav


__all__ = [
    "PX4_CUSTOM_MODE_OFFBOARD",
    "PX4_MAIN_MODE_OFFBOARD",
    "mavlink",
    "mavutil",
    "new_parser",
    "px4_main_mode",
]
