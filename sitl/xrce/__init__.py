"""The autopilot role as PX4's uXRCE-DDS client (``python -m sitl autopilot --link xrce``).

Modules: ``entities`` (what PX4 creates, named and ordered per PX4 version), ``client``
(:class:`~sitl.xrce.client.XrceClient`: the DDS-XRCE session as PX4's client runs it), ``timesync`` and
``liveness`` (its time sync and in-session pings), ``samples`` (DATA routing, WRITE_DATA bodies, the
vehicle_command service) — all pure — and ``role`` (:class:`~sitl.xrce.role.XrceRole`: the UDP socket and the
run loops around the client and sitl.uorb's autopilot). The protocol codec is tiltlink's
(:mod:`tiltlink.wire.xrce`); its independent check is the datagrams PX4 sent and accepted (tests/xrce_golden.py).
"""
