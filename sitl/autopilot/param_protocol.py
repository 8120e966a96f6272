"""The MAVLink parameter protocol as PX4 answers it, over a :class:`~sitl.autopilot.params.ParamTable`.

- PARAM_REQUEST_LIST: ``_HASH_CHECK`` first (INT32, index 65535), then every parameter alphabetically from
  index 0; param_count is the number of parameters without ``_HASH_CHECK`` (PX4: 899 messages, count 898).
- PARAM_REQUEST_READ: by name when param_index is -1, else by index; an unknown name or index answers
  PARAM_ERROR with MAV_PARAM_ERROR_DOES_NOT_EXIST (1), as PX4 main does. ``_HASH_CHECK`` reads by name.
- PARAM_SET: PARAM_VALUE with the new value at once; an unknown name answers PARAM_ERROR 1, a value out of
  range, non-finite, fractional for an INT32 or of the wrong param_type PARAM_ERROR 2.

INT32 values travel bytewise in the float field (tiltlink.wire.params.encode_value). Replies go to the peer
(the sender); PARAM_ERROR names the requester in target_system / target_component.
"""

from __future__ import annotations

from sitl.autopilot.params import HASH_CHECK, HASH_CHECK_INDEX, ParamTable
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.params import INT32, decode_value, encode_value

__all__ = ["PARAM_MESSAGES", "handle_param_message", "send_all", "send_one"]

PARAM_MESSAGES = frozenset({"PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"})
"""The message types :func:`handle_param_message` answers (all addressed: target_system/target_component)."""


def _name(raw: str | bytes) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes | bytearray) else str(raw)
    return text.split("\x00", 1)[0]


def send_one(mav: mavlink.MAVLink, table: ParamTable, name: str) -> None:
    """PARAM_VALUE for one parameter (or ``_HASH_CHECK``)."""
    if name == HASH_CHECK:
        mav.param_value_send(HASH_CHECK.encode(), encode_value(table.hash_check(), INT32), INT32, len(table),
                             HASH_CHECK_INDEX)  # fmt: skip
        return
    p = table.param(name)
    assert p is not None
    mav.param_value_send(name.encode(), encode_value(p.value, p.ptype), p.ptype, len(table), table.index(name))


def send_all(mav: mavlink.MAVLink, table: ParamTable) -> None:
    """The answer to PARAM_REQUEST_LIST: ``_HASH_CHECK``, then index 0, 1, ... ."""
    send_one(mav, table, HASH_CHECK)
    for name in table.names:
        send_one(mav, table, name)


def _error(mav: mavlink.MAVLink, msg: mavlink.MAVLink_message, name: str, index: int, error: int) -> None:
    mav.param_error_send(msg.get_srcSystem(), msg.get_srcComponent(), name.encode()[:16], index, error)


def handle_param_message(mav: mavlink.MAVLink, table: ParamTable, msg: mavlink.MAVLink_message) -> str:
    """Answer one PARAM_* message addressed to us; returns what happened in a few words (for the counters)."""
    mtype = msg.get_type()
    if mtype == "PARAM_REQUEST_LIST":
        send_all(mav, table)
        return "list sent"
    if mtype == "PARAM_REQUEST_READ":
        index = int(msg.param_index)
        if index == -1:
            name = _name(msg.param_id)
            if name != HASH_CHECK and name not in table:
                _error(mav, msg, name, -1, 1)
                return "read of an unknown name"
        else:
            p = table.at(index)
            if p is None:
                _error(mav, msg, _name(msg.param_id), index, 1)
                return "read of an unknown index"
            name = p.name
        send_one(mav, table, name)
        return "read"
    # PARAM_SET
    name = _name(msg.param_id)
    p = table.param(name)
    if p is None:
        _error(mav, msg, name, -1, 1)
        return "set of an unknown name"
    ptype = int(msg.param_type)
    error = table.set(name, decode_value(float(msg.param_value), p.ptype), ptype)
    if error:
        _error(mav, msg, name, table.index(name), error)
        return "set refused"
    send_one(mav, table, name)
    return "set"
