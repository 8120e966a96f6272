"""Built-in SITL: a quadcopter vehicle model that speaks MAVLink like PX4 and its simulators do.

This package stands in for PX4 and its simulators: it imports nothing from ``tiltlink``.
"""
