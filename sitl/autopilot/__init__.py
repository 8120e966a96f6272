"""``python -m sitl autopilot``: the built-in SITL playing PX4 on the offboard (onboard) UDP link.

Binds UDP 14580 and sends to 127.0.0.1:14540 like PX4 SITL (``--port``, ``--peer``); after the first valid
MAVLink message it answers wherever that came from. Identity sys 1 / comp 1. The vehicle is sitl.dynamics;
wire frames are PX4's (earth NED with the origin at the start point, body FRD).

Setpoints (OFFBOARD): SET_ATTITUDE_TARGET (82) with body rates or an attitude, SET_POSITION_TARGET_LOCAL_NED (84)
through PX4's position controller (sitl.autopilot.offboard_position, sitl.px4.position), in both branches
(profiles px4-1.14 and px4-1.13), and with
``--profile px4-1.13`` also SET_ACTUATOR_CONTROL_TARGET (139) group 0, mixed as sitl.px4.mixer documents.
Each accepted setpoint is proof of life; non-finite ones are rejected (counted, no proof of life).

Time: real time by default (physics at physics_rate_hz paced by the wall clock). With ``--lockstep`` the
simulated clock advances exactly one control period (1/--rate) per received setpoint message addressed to
this vehicle, whether accepted, rejected (NaN) or ignored by the profile (139 under px4-1.14): a client that
stops sending stops the clock, so a client tests setpoint loss by sending setpoints that are not proof of life.
Telemetry follows simulated time; while the clock stands still a HEARTBEAT still goes out every wall second.
``--lockstep-idle S`` lets the clock run in real time after S wall seconds without a setpoint (until the next
one), so a client that simply stops meets the offboard-loss failsafe as it would on PX4.

``--link zenoh`` plays PX4's zenoh module instead (uORB topics over a Zenoh router; sitl.zenoh), ``--link xrce``
PX4's uXRCE-DDS client (DDS-XRCE over UDP to an agent; sitl.xrce), both through sitl.uorb, with the
same core, commander and timing.

Ground stations: PX4's parameter protocol over 102 PX4 parameters that act at once, the streams a
ground station reads (GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION, BATTERY_STATUS, SYS_STATUS, VFR_HUD),
AUTOPILOT_VERSION with PX4's capabilities; FTP and mission requests answered at once (NAK, count 0, upload
refused with the reason); STATUSTEXT chunked past 50 bytes; every first refusal of a kind also a STATUSTEXT.

Built-in modes (sitl.px4.navigator): NAV_TAKEOFF -> AUTO.TAKEOFF (accepted disarmed; arming climbs to
MIS_TAKEOFF_ALT, then AUTO.LOITER), NAV_LAND, NAV_RETURN_TO_LAUNCH, and the offboard-loss failsafes.

Modules: ``config`` (profiles, the ``[sim.autopilot]`` tunables), ``core`` (:class:`AutopilotCore`: vehicle,
commander, controllers, setpoints; no sockets), ``commands`` (COMMAND_LONG/INT, a table of handlers),
``streams`` (telemetry and its rates), ``battery`` (the simulated pack), ``params`` (the parameter table and
its encoding), ``param_defaults`` (the table from the vehicle file), ``param_protocol`` (PARAM_*), ``tuning``
(what a parameter does to the running autopilot), ``ground`` (FTP, missions, chunked STATUSTEXT),
``estimation`` (``--estimator``, ``--seed``, ``--truth-log``: sitl.estimator and sitl.truth_log), ``server``
(the UDP socket, the run loops, the command line: ``sitl.autopilot.server.main``, not re-exported here because
the server imports the Zenoh and XRCE roles, which import this package's ``commands``) and ``common`` (ids and
checks they share). The commander's state machine and the controllers are in sitl.px4.
"""

from sitl.autopilot.config import (
    AutopilotConfig,
    load_autopilot_config,
    load_vehicle_with_autopilot,
    parse_autopilot_table,
)
from sitl.autopilot.core import AutopilotCore

__all__ = [
    "AutopilotConfig",
    "AutopilotCore",
    "load_autopilot_config",
    "load_vehicle_with_autopilot",
    "parse_autopilot_table",
]
