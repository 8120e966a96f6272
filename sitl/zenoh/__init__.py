"""The autopilot role over Zenoh, as PX4's zenoh module bridges uORB (``python -m sitl autopilot --link zenoh``).

Modules: ``cdr`` (a CDR codec driven by message descriptions), ``messages`` (PX4's layouts, topics and type
hashes), ``tokens`` (key expressions, liveliness tokens, GID, attachment), ``telemetry`` (what is published,
when), ``autopilot`` (:class:`ZenohAutopilot`: the MAVLink role's core fed by uORB topics; no sockets),
``session`` (the Zenoh client session) and ``bridge`` (the run loops). Wire details: docs/px4.md#zenoh-keys-and-tokens
and the sections after it. Like the rest of sitl this imports nothing from tiltlink; tiltlink's own Zenoh codec is
written independently and the two are held to each other by tests/test_zenoh_twins.py.
"""
