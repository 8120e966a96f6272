"""Wire formats, one copy for both sides: tiltlink's links and the SITL (which stands in for PX4) import these.

What belongs here: byte layouts and pure codecs — MAVLink framing and signing, PX4's parameter value encoding, the
NED/FRD <-> paper frame conversion, the CDR codec with PX4's uORB message descriptions, Zenoh key / token /
attachment formats, the DDS-XRCE protocol, and the vehicle-config schema with its limits. What does not: sockets,
clocks, PX4 *behaviour* (the SITL models that independently) and anything else from tiltlink. The rule is enforced
by import-linter (pyproject.toml): ``tiltlink.wire`` imports no other tiltlink or sitl module, and ``sitl`` imports
nothing of tiltlink but ``tiltlink.wire``.
"""
