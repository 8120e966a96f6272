"""What ``tiltlink probe`` concludes from what PX4 said: its version, the set-point outputs it takes on the link,
how an offboard loss ends, and the one-line verdict. Pure functions over decoded values (the probe reads them).

Outputs per link (README "Which output reaches which PX4"): over MAVLink PX4 v1.14 and later take body rates
only (SET_ATTITUDE_TARGET); before v1.14, or when AUTOPILOT_VERSION claims SET_ACTUATOR_TARGET, also normalized
torque and thrust (SET_ACTUATOR_CONTROL_TARGET). Over Zenoh and uXRCE-DDS an output is taken when PX4 subscribes to
its topics, ``offboard_control_mode`` and ``vehicle_command`` among them. Over uXRCE-DDS the PX4 version shows in
the names PX4 announces: ``_vN`` suffixes from v1.16 on; without them, the vehicle_command replier from v1.15.
The verdict recommends the output that runs most of the paper in tiltlink: motors, then torque-thrust, then rates.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

__all__ = [
    "CAP_SET_ACTUATOR_TARGET",
    "CAP_SET_ATTITUDE_TARGET",
    "COM_OBL_RC_ACT",
    "COM_RC_IN_MODE",
    "OFFBOARD_LOSS_PARAMS",
    "OUTPUT_PREFERENCE",
    "Readiness",
    "mavlink_outputs",
    "offboard_loss",
    "px4_version",
    "uorb_missing",
    "xrce_px4_version",
]

CAP_SET_ATTITUDE_TARGET = 128  # MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
CAP_SET_ACTUATOR_TARGET = 1024  # MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET (PX4 v1.13 claims it)
OUTPUT_PREFERENCE = ("motors", "torque-thrust", "rates")
"""Most of the paper in tiltlink first: the whole law and allocation, then law + allocation, then the law only."""

OFFBOARD_LOSS_PARAMS = ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "COM_RC_IN_MODE")
"""How an offboard loss ends: after how long, with which action, and whether an RC is expected at all."""

COM_OBL_RC_ACT = {
    0: "position", 1: "altitude", 2: "manual", 3: "return", 4: "land", 5: "hold", 6: "terminate", 7: "disarm",
}  # fmt: skip
"""PX4's offboard-loss action (while RC is available; without RC PX4 falls back further, to return or land)."""

COM_RC_IN_MODE = {
    0: "RC only", 1: "joystick only", 2: "RC and joystick, with fallback", 3: "RC or joystick, first kept",
    4: "no stick input",
}  # fmt: skip
"""PX4's manual-control source (v1.14 names); 4: no RC expected, so an RC loss is no failsafe of its own."""

_RELEASE_TYPES = {0: "dev", 64: "alpha", 128: "beta", 192: "rc", 255: ""}


def px4_version(flight_sw_version: int) -> tuple[tuple[int, int, int], str]:
    """AUTOPILOT_VERSION.flight_sw_version (0xMMmmpptt) as ((major, minor, patch), "1.14.0" or "1.15.0-dev")."""
    v = int(flight_sw_version)
    triple = ((v >> 24) & 0xFF, (v >> 16) & 0xFF, (v >> 8) & 0xFF)
    kind = v & 0xFF
    tag = _RELEASE_TYPES.get(kind, f"type {kind}" if kind < 64 else "rc" if kind >= 192 else "beta")
    return triple, ".".join(map(str, triple)) + (f"-{tag}" if tag else "")


def mavlink_outputs(version: tuple[int, int, int] | None, capabilities: int | None) -> tuple[str, ...]:
    """The ``--output`` modes PX4 takes over MAVLink: rates always, torque-thrust before v1.14 or when claimed.
    ``version`` None (no AUTOPILOT_VERSION): v1.14 or later is assumed (rates only, the safe answer)."""
    actuator = (version is not None and version < (1, 14, 0)) or bool((capabilities or 0) & CAP_SET_ACTUATOR_TARGET)
    return ("torque-thrust", "rates") if actuator else ("rates",)


def uorb_missing(
    subscribed: Iterable[str], setpoints: Mapping[str, Sequence[str]], always: Iterable[str]
) -> dict[str, tuple[str, ...]]:
    """Per output mode of ``setpoints`` (mode -> its set-point topics), the topics it needs (those and ``always``)
    that PX4 does not subscribe to, in that order; an empty tuple: PX4 takes that output."""
    have = set(subscribed)
    base = tuple(always)
    return {
        mode: tuple(t for t in dict.fromkeys((*base, *topics)) if t not in have) for mode, topics in setpoints.items()
    }


def xrce_px4_version(candidates: Sequence[str], versioned: bool, service: bool) -> str:
    """The PX4 versions consistent with what its uXRCE-DDS client announced, and why: ``PX4 v1.16, v1.17 or main
    (_vN topic names)``, ``PX4 v1.15 (no _vN names, a vehicle_command replier)``."""
    why = "_vN topic names" if versioned else f"no _vN names, {'a' if service else 'no'} vehicle_command replier"
    if not candidates:
        return f"no PX4 version tiltlink carries ({why})"
    names = list(candidates)
    text = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]
    return f"PX4 {text} ({why})"


def offboard_loss(values: Mapping[str, float | int]) -> tuple[dict[str, str], str]:
    """The offboard-loss parameters as text (absent ones say so) and a line: ``after 1 s without set points: return
    (COM_OBL_RC_ACT 3); manual control: RC only``."""
    out: dict[str, str] = {}
    t = values.get("COM_OF_LOSS_T")
    out["COM_OF_LOSS_T"] = f"{float(t):g} s" if t is not None else "absent"
    act = values.get("COM_OBL_RC_ACT")
    out["COM_OBL_RC_ACT"] = f"{COM_OBL_RC_ACT.get(int(act), 'unknown')} ({int(act)})" if act is not None else "absent"
    rc = values.get("COM_RC_IN_MODE")
    out["COM_RC_IN_MODE"] = f"{COM_RC_IN_MODE.get(int(rc), 'unknown')} ({int(rc)})" if rc is not None else "absent"
    when = f"after {out['COM_OF_LOSS_T']} without set points" if t is not None else "on offboard loss"
    return out, f"{when}: {out['COM_OBL_RC_ACT']}; manual control: {out['COM_RC_IN_MODE']}"


@dataclass
class Readiness:
    """The probe's findings (filled in by the shell as it reads) and the verdict they give."""

    url: str
    config: str
    protocol: str = ""  # "MAVLink" / "Zenoh" / "XRCE-DDS"; "" = nothing answered
    autopilot: str = ""
    outputs: tuple[str, ...] = ()
    problems: list[str] = field(default_factory=list)  # each one makes it not ready
    notes: list[str] = field(default_factory=list)  # said, not blocking
    rate_gains_match: bool = True  # PX4's rate P equals the law's K_d (matters for rates)

    def best_output(self) -> str | None:
        return next((o for o in OUTPUT_PREFERENCE if o in self.outputs), None)

    @property
    def ready(self) -> bool:
        return not self.problems and self.best_output() is not None

    def verdict(self, extra_args: Iterable[str] = ()) -> str:
        """``ready: tiltlink run --connect URL --config NAME --output MODE`` or ``not ready: why; why``."""
        best = self.best_output()
        if not self.ready:
            why = self.problems or ["PX4 takes none of tiltlink's outputs on this link"]
            return "not ready: " + "; ".join(why)
        args = [f"--connect {self.url}", f"--config {self.config}", f"--output {best}", *extra_args]
        if best == "rates" and not self.rate_gains_match:
            args.append("--px4-rate-gains match")
        return "ready: tiltlink run " + " ".join(args)
