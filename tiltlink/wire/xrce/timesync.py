"""Time synchronization arithmetic (DDS-XRCE TIMESTAMP / TIMESTAMP_REPLY, NTP-style), both ends, no clock.

The client sends its clock t0; the agent answers with t0 echoed (originate), its clock on receipt t1 (receive)
and on sending t2 (transmit); the client reads its clock t3 on arrival. Then, as eProsima's client computes it,
the client's offset to the agent is ``((t0 + t3) - (t1 + t2)) / 2`` (client minus agent) and the round trip
``(t3 - t0) - (t2 - t1)``. PX4 keeps a sample only if its round trip is under 10 ms, and adds the agent-minus-
client offset to every timestamp it publishes, so telemetry arrives in the agent's clock.
"""

from __future__ import annotations

from tiltlink.wire.xrce.session_payloads import Time, Timestamp, TimestampReply


def timestamp_reply(request: Timestamp, receive_ns: int, transmit_ns: int) -> TimestampReply:
    """The agent's answer: ``receive_ns`` when the TIMESTAMP arrived, ``transmit_ns`` when the reply leaves
    (both the agent's clock [ns])."""
    return TimestampReply(Time.from_ns(transmit_ns), Time.from_ns(receive_ns), request.transmit)


def client_offset_ns(reply: TimestampReply, arrival_ns: int) -> int:
    """Client clock minus agent clock [ns], from a reply that reached the client at ``arrival_ns`` (its clock)."""
    t0, t1, t2 = reply.originate.to_ns(), reply.receive.to_ns(), reply.transmit.to_ns()
    return ((t0 + arrival_ns) - (t1 + t2)) // 2


def round_trip_ns(reply: TimestampReply, arrival_ns: int) -> int:
    """The exchange's round trip without the agent's processing time [ns]."""
    t0, t1, t2 = reply.originate.to_ns(), reply.receive.to_ns(), reply.transmit.to_ns()
    return (arrival_ns - t0) - (t2 - t1)
