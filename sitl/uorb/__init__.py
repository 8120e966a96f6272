"""PX4 behind its uORB bridges, independent of the transport (``python -m sitl autopilot --link zenoh|xrce``).

Modules: ``autopilot`` (:class:`~sitl.uorb.autopilot.UorbAutopilot`: the MAVLink role's core fed by uORB topics
by ROS name, PX4's land detector in front of the commander; no sockets) and ``telemetry`` (what is published,
when, per bridge). The transports are sitl.zenoh and sitl.xrce.
"""
