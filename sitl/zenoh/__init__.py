"""The autopilot role over Zenoh, as PX4's zenoh module bridges uORB (``python -m sitl autopilot --link zenoh``).

Modules: ``autopilot`` (:class:`ZenohAutopilot`: sitl.uorb's autopilot keyed by Zenoh key; no sockets),
``session`` (the Zenoh client session) and ``bridge`` (the run loops).
The wire formats (CDR codec, PX4's message layouts, keys, tokens, attachment) are tiltlink's, from
:mod:`tiltlink.wire` (the one part of tiltlink the SITL imports); their independent check is the golden vectors
PX4 sent and accepted (tests/unit/wire/test_uorb_golden.py).
"""
