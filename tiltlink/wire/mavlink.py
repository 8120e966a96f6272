"""The one place in the repository where pymavlink's process-global choices are made: MAVLink 2, dialect
``common``. tiltlink's MAVLink link and the SITL both import ``mavutil`` and ``mavlink`` from here, never from
``pymavlink`` directly, so the environment variable is always set before pymavlink's first import.

Also here: MAVLink's X.25 checksum, a parser object that writes nowhere, the declared field types of a message,
and PX4's layout of HEARTBEAT.custom_mode.
"""

from __future__ import annotations

import functools
import os

os.environ["MAVLINK20"] = "1"  # must be set before pymavlink.mavutil is first imported

from typing import Any

# MAVLink's X.25 checksum (CRC-16/MCRF4XX) in C, ``mcrf4xx(data, initial=0xFFFF) -> int``: the same function
# pymavlink itself uses whenever fastcrc is importable (a declared dependency), so packing, parsing and
# pymavlink all run one CRC code in every environment. Equal to pymavlink's pure-Python x25crc (tested).
from fastcrc.crc16 import mcrf4xx
from pymavlink import mavutil

mavutil.set_dialect("common")
mavlink = mavutil.mavlink


def px4_main_mode(custom_mode: int) -> int:
    """PX4 main mode (1 MANUAL ... 6 OFFBOARD) from a HEARTBEAT custom_mode."""
    return (int(custom_mode) >> 16) & 0xFF


def new_parser(src_system: int = 255, src_component: int = 190) -> mavlink.MAVLink:
    """A MAVLink 2 encoder/decoder that writes nowhere (use ``pack`` and send the bytes yourself) [-]."""
    mav = mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.robust_parsing = True
    return mav


class Outbox:
    """File-like sink for pymavlink's ``MAVLink.send`` (which also advances the sequence number): the bytes
    collect in ``buf`` until the caller sends them."""

    def __init__(self) -> None:
        self.buf = bytearray()

    def write(self, data: bytes) -> None:
        self.buf += data


def field_types(msg: Any) -> dict[str, str]:
    """A pymavlink message's declared field types by name, as the MAVLink XML writes them (``"float"``,
    ``"uint8_t[4]"``, ``"char[50]"``), from its class's field list (memoized per class: do not modify)."""
    return _class_field_types(type(msg))


@functools.cache
def _class_field_types(cls: type) -> dict[str, str]:
    # fieldtypes follow fieldnames (the XML order), array_lengths the wire order (ordered_fieldnames)
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))  # type: ignore[attr-defined]
    return {
        name: f"{t}[{lengths[name]}]" if lengths.get(name) else t
        for name, t in zip(cls.fieldnames, cls.fieldtypes, strict=True)  # type: ignore[attr-defined]
    }


__all__ = [
    "Outbox",
    "field_types",
    "mavlink",
    "mavutil",
    "mcrf4xx",
    "new_parser",
    "px4_main_mode",
]
