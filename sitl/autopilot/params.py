"""PX4's parameters as the SITL's autopilot role keeps them: a pure table (names, types, ranges, values) and the
``_HASH_CHECK`` value. The value encoding in PARAM_VALUE's float field is ``tiltlink.wire.params``.

No sockets, no clock: the MAVLink exchange is in sitl.autopilot.param_protocol, the defaults (from the vehicle
file) in sitl.autopilot.param_defaults, and what a change does to the vehicle in sitl.autopilot.core.

Types are MAV_PARAM_TYPE: INT32 (6) and REAL32 (9), the only two PX4 uses.

Read-only parameters (``vehicle=True``: SIH_*, CA_ROTOR*, CA_METHOD, MAV_SYS_ID) accept a PARAM_SET and
report the new value, as PX4 does, but the vehicle does not change: on PX4 these take effect after a reboot,
and this SITL never reboots.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from tiltlink.wire.params import INT32, REAL32, f32

__all__ = [
    "HASH_CHECK",
    "HASH_CHECK_INDEX",
    "Param",
    "ParamTable",
]

HASH_CHECK = "_HASH_CHECK"
HASH_CHECK_INDEX = 65535
"""PARAM_VALUE.param_index of ``_HASH_CHECK`` (PX4 sends it first, outside the indexed list)."""

# MAV_PARAM_ERROR
ERR_NONE, ERR_DOES_NOT_EXIST, ERR_VALUE_OUT_OF_RANGE = 0, 1, 2
ERR_TYPE_MISMATCH = ERR_VALUE_OUT_OF_RANGE
"""A PARAM_SET with the wrong param_type: pymavlink 2.4.x's common.xml has no type-mismatch code (it ends at
READ_ONLY 5), so it is reported as VALUE_OUT_OF_RANGE."""

_F = struct.Struct("<f")
_I = struct.Struct("<i")


@dataclass
class Param:
    """One parameter: PX4 name (at most 16 characters), MAV_PARAM_TYPE, value, allowed range, meaning."""

    name: str
    ptype: int
    value: float
    lo: float = -math.inf
    hi: float = math.inf
    unit: str = ""
    vehicle: bool = False
    """True: describes the vehicle; a set is accepted and reported but changes nothing (reboot on PX4)."""

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= 16 or self.ptype not in (INT32, REAL32):
            raise ValueError(f"bad parameter {self.name!r} type {self.ptype}")
        self.value = self._stored(self.value)

    def _stored(self, value: float) -> float:
        return float(int(value)) if self.ptype == INT32 else f32(float(value))


class ParamTable:
    """The parameters in PX4's order (alphabetical by name, index from 0), with change listeners.

    ``set`` checks the type and the range; a listener ``(name, value) -> None`` is called after every
    accepted change (the autopilot applies it at once).
    """

    def __init__(self, params: Iterable[Param]) -> None:
        self._by_name: dict[str, Param] = {}
        for p in params:
            if p.name in self._by_name:
                raise ValueError(f"duplicate parameter {p.name}")
            self._by_name[p.name] = p
        self.names: list[str] = sorted(self._by_name)
        self._index = {n: i for i, n in enumerate(self.names)}
        self._listeners: list[Callable[[str, float], None]] = []

    def __len__(self) -> int:
        """param_count: the number of parameters without ``_HASH_CHECK``."""
        return len(self.names)

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __getitem__(self, name: str) -> float:
        return self._by_name[name].value

    def param(self, name: str) -> Param | None:
        return self._by_name.get(name)

    def index(self, name: str) -> int:
        return self._index[name]

    def at(self, index: int) -> Param | None:
        return self._by_name[self.names[index]] if 0 <= index < len(self.names) else None

    def listen(self, fn: Callable[[str, float], None]) -> None:
        self._listeners.append(fn)

    def set(self, name: str, value: float, ptype: int | None = None) -> int:
        """Set a parameter; returns a MAV_PARAM_ERROR (0: accepted, listeners called).

        ``ptype`` (a PARAM_SET's param_type, None: trust the caller) must match the parameter's type; the value
        must be finite, within the range, and an integer for INT32.
        """
        p = self._by_name.get(name)
        if p is None:
            return ERR_DOES_NOT_EXIST
        if ptype is not None and ptype != p.ptype:
            return ERR_TYPE_MISMATCH
        if not math.isfinite(value) or not p.lo <= value <= p.hi or (p.ptype == INT32 and value != int(value)):
            return ERR_VALUE_OUT_OF_RANGE
        p.value = p._stored(value)
        for fn in self._listeners:
            fn(name, p.value)
        return ERR_NONE

    def hash_check(self) -> int:
        """``_HASH_CHECK``: CRC-32 (zlib, the IEEE polynomial) over each parameter's name bytes followed by its
        4 value bytes (INT32 little-endian, REAL32 IEEE single), alphabetically; as a signed INT32.

        PX4's param_hash_check is likewise a CRC-32 over the names and values; the exact bytes differ (it
        covers only parameters in use), so clients must treat the number as opaque: equal means unchanged.
        """
        crc = 0
        for n in self.names:
            p = self._by_name[n]
            raw = _I.pack(int(p.value)) if p.ptype == INT32 else _F.pack(p.value)
            crc = zlib.crc32(raw, zlib.crc32(n.encode(), crc))
        return _I.unpack(struct.pack("<I", crc))[0]
