"""PX4's flight modes as MAVLink shows them, and the commander's arming/mode/failsafe state machine.

Pure: no sockets, no clock of its own. Every method that depends on time takes ``now`` [s] (simulated time),
so tests drive it with plain numbers. Values reproduce what a real PX4 SITL reported on the offboard link
(docs/px4.md#modes-and-heartbeat):

- custom_mode = main << 16 | sub << 24 (px4_custom_mode.h), e.g. OFFBOARD 0x00060000, AUTO.LOITER 0x03040000.
- base_mode = CUSTOM_MODE_ENABLED (1) + SAFETY_ARMED (128) when armed + the mode's flags: AUTO.* add
  AUTO|GUIDED|STABILIZE (4+8+16 -> 29 disarmed), POSCTL adds MANUAL_INPUT|STABILIZE (64+16 -> 81),
  OFFBOARD adds nothing (1 disarmed, 129 armed).
- system_status: 4 ACTIVE when armed, 5 CRITICAL when armed with a failsafe active, 3 STANDBY when disarmed
  and ready to arm, 0 UNINIT when disarmed and arming would be refused (e.g. OFFBOARD selected without a live
  setpoint stream: observed base_mode 1, status 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import NamedTuple

__all__ = [
    "AUTO_LAND",
    "AUTO_LOITER",
    "AUTO_RTL",
    "AUTO_TAKEOFF",
    "OFFBOARD",
    "POSCTL",
    "Commander",
    "CommanderParams",
    "FailsafeAction",
    "Mode",
    "base_mode",
    "custom_mode",
    "mode_from_custom",
    "mode_name",
]

# MAV_RESULT
ACCEPTED = 0
TEMPORARILY_REJECTED = 1
DENIED = 2
UNSUPPORTED = 3
FAILED = 4

# MAV_MODE_FLAG
FLAG_CUSTOM_MODE_ENABLED = 1
FLAG_AUTO_ENABLED = 4
FLAG_GUIDED_ENABLED = 8
FLAG_STABILIZE_ENABLED = 16
FLAG_MANUAL_INPUT_ENABLED = 64
FLAG_SAFETY_ARMED = 128

# MAV_STATE
STATE_UNINIT = 0
STATE_STANDBY = 3
STATE_ACTIVE = 4
STATE_CRITICAL = 5

# MAV_SEVERITY
SEVERITY_CRITICAL = 2
SEVERITY_WARNING = 4
SEVERITY_INFO = 6

# PX4 main modes (px4_custom_mode.h)
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED = 1, 2, 3, 4, 5, 6, 7
# PX4 AUTO sub modes
SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 2, 3, 4, 5, 6


class Mode(NamedTuple):
    """A PX4 mode as (main mode, sub mode); sub is 0 except under AUTO."""

    main: int
    sub: int = 0


OFFBOARD = Mode(MAIN_OFFBOARD)
POSCTL = Mode(MAIN_POSCTL)
AUTO_LOITER = Mode(MAIN_AUTO, SUB_LOITER)
AUTO_RTL = Mode(MAIN_AUTO, SUB_RTL)
AUTO_LAND = Mode(MAIN_AUTO, SUB_LAND)
AUTO_TAKEOFF = Mode(MAIN_AUTO, SUB_TAKEOFF)
SUPPORTED_MODES = (OFFBOARD, POSCTL, AUTO_LOITER, AUTO_RTL, AUTO_LAND, AUTO_TAKEOFF)
"""Modes this SITL can run: OFFBOARD plus the built-in behaviours of sitl.px4.navigator."""

_NAMES = {
    MAIN_MANUAL: "MANUAL",
    MAIN_ALTCTL: "ALTCTL",
    MAIN_POSCTL: "POSCTL",
    MAIN_ACRO: "ACRO",
    MAIN_OFFBOARD: "OFFBOARD",
    MAIN_STABILIZED: "STABILIZED",
}
_AUTO_NAMES = {SUB_TAKEOFF: "TAKEOFF", SUB_LOITER: "LOITER", SUB_MISSION: "MISSION", SUB_RTL: "RTL", SUB_LAND: "LAND"}


def custom_mode(mode: Mode) -> int:
    """HEARTBEAT.custom_mode for a mode: main mode in bits 16-23, sub mode in bits 24-31."""
    return ((mode.main & 0xFF) << 16) | ((mode.sub & 0xFF) << 24)


def mode_from_custom(custom: int) -> Mode:
    """Inverse of :func:`custom_mode`."""
    return Mode((custom >> 16) & 0xFF, (custom >> 24) & 0xFF)


def mode_name(mode: Mode) -> str:
    """ "OFFBOARD", "AUTO.LOITER", ... ("UNKNOWN(main,sub)" for anything else)."""
    if mode.main == MAIN_AUTO:
        sub = _AUTO_NAMES.get(mode.sub)
        return f"AUTO.{sub}" if sub else f"UNKNOWN({mode.main},{mode.sub})"
    return _NAMES.get(mode.main, f"UNKNOWN({mode.main},{mode.sub})")


def base_mode(mode: Mode, armed: bool) -> int:
    """HEARTBEAT.base_mode as PX4 fills it (commander's get_mavlink_mode_state)."""
    flags = FLAG_CUSTOM_MODE_ENABLED | (FLAG_SAFETY_ARMED if armed else 0)
    if mode.main == MAIN_AUTO:
        flags |= FLAG_AUTO_ENABLED | FLAG_GUIDED_ENABLED | FLAG_STABILIZE_ENABLED
    elif mode.main in (MAIN_POSCTL, MAIN_ALTCTL, MAIN_STABILIZED, MAIN_MANUAL):
        flags |= FLAG_MANUAL_INPUT_ENABLED | FLAG_STABILIZE_ENABLED
    elif mode.main == MAIN_ACRO:
        flags |= FLAG_MANUAL_INPUT_ENABLED
    return flags


class FailsafeAction(Enum):
    """What the commander does when the offboard setpoint stream is lost while armed (COM_OBL_RC_ACT-like)."""

    RTL = "rtl"
    """Return to the launch point at the current altitude, then land and disarm (PX4 with no RC: observed)."""
    HOLD = "hold"
    """AUTO.LOITER: hold the current position."""
    LAND = "land"
    """AUTO.LAND: descend where it is, then disarm."""
    DISARM = "disarm"
    """Stop the motors at once."""


@dataclass(frozen=True)
class CommanderParams:
    """The commander's tunables, PX4 parameter names in brackets."""

    offboard_loss_timeout: float = 1.0
    """[s] (COM_OF_LOSS_T) setpoint age after which offboard control is no longer *available* (arming into
    OFFBOARD and switching to it are refused); the flight itself goes on (see ``offboard_loss_switch_delay``)."""
    offboard_loss_switch_delay: float = 1.0
    """[s] how much longer a setpoint gap must last before the failsafe switches (not a PX4 parameter).

    Observed on PX4 main with COM_OF_LOSS_T 1.0 (docs/px4.md#offboard-loss): the heartbeat changed once,
    1.7-2.03 s after the last setpoint; gaps of 1.5 s and 1.9 s left no trace. PX4's source has no latch here:
    OffboardChecks sets ``offboard_control_signal_lost`` from the setpoint age (COM_OF_LOSS_T) on every
    check, and the failsafe framework applies the mode fallback (COM_OBL_RC_ACT) while the flag is set, with
    UserTakeoverAllowed::Always, so COM_FAIL_ACT_T's hold delay is not involved and a flag that clears removes
    the action (ClearCondition::WhenConditionClears). The extra ~1 s between the flag and the switch was not
    found in the source read for this model; it is taken from the measurement."""
    failsafe: FailsafeAction = FailsafeAction.RTL
    """Action on offboard loss while armed."""
    disarm_preflight: float = 10.0
    """[s] (COM_DISARM_PRFLT) auto-disarm when still landed this long after arming (negative: never)."""
    disarm_land: float = 2.0
    """[s] (COM_DISARM_LAND) auto-disarm after touching down from flight (negative: never)."""


class Commander:
    """PX4 commander, reduced to what the offboard link sees: arming, mode selection, offboard loss.

    Starts disarmed in AUTO.LOITER. Call :meth:`setpoint` for every accepted setpoint (proof of life) and
    :meth:`update` every control step with the vehicle's landed flag. Messages to the ground (STATUSTEXT)
    accumulate in :attr:`texts` as (severity, text); the caller drains the list.
    """

    def __init__(self, params: CommanderParams | None = None) -> None:
        self.params = params or CommanderParams()
        self.mode: Mode = AUTO_LOITER
        self.armed = False
        self.failsafe_active = False
        self.texts: list[tuple[int, str]] = []
        self.disarm_reason = ""
        """Why the last disarm happened: "external command", "auto preflight disarming", "landing", "failsafe"."""
        self._last_setpoint = -math.inf
        self._armed_at = 0.0
        self._took_off = False
        self._touchdown_at: float | None = None

    # -- proof of life --------------------------------------------------------------------------------------
    def setpoint(self, now: float) -> None:
        """An accepted offboard setpoint arrived at ``now`` [s]."""
        self._last_setpoint = now

    def offboard_alive(self, now: float) -> bool:
        """True while the last accepted setpoint is younger than COM_OF_LOSS_T (offboard *available*)."""
        return now - self._last_setpoint <= self.params.offboard_loss_timeout

    def offboard_lost(self, now: float) -> bool:
        """True once the setpoint gap is long enough for the failsafe to switch (COM_OF_LOSS_T + the
        observed switch delay). Nothing is latched before: a setpoint in time leaves no trace."""
        p = self.params
        return now - self._last_setpoint > p.offboard_loss_timeout + p.offboard_loss_switch_delay

    # -- what the heartbeat shows ---------------------------------------------------------------------------
    def ready_to_arm(self, now: float) -> bool:
        """Whether an arm command would be accepted now (the selected mode can run)."""
        return self.mode != OFFBOARD or self.offboard_alive(now)

    def heartbeat(self, now: float) -> tuple[int, int, int]:
        """(base_mode, custom_mode, system_status) for a HEARTBEAT sent at ``now``."""
        if self.armed:
            status = STATE_CRITICAL if self.failsafe_active else STATE_ACTIVE
        else:
            status = STATE_STANDBY if self.ready_to_arm(now) else STATE_UNINIT
        return base_mode(self.mode, self.armed), custom_mode(self.mode), status

    # -- commands -------------------------------------------------------------------------------------------
    def set_mode(self, mode: Mode, now: float) -> int:
        """DO_SET_MODE / SET_MODE: returns the MAV_RESULT.

        OFFBOARD needs a live setpoint stream while armed (TEMPORARILY_REJECTED otherwise); while disarmed it
        is accepted and recorded, as observed on PX4 (arming is then refused until setpoints stream). Modes
        this SITL cannot fly are TEMPORARILY_REJECTED with a STATUSTEXT.
        """
        mode = Mode(int(mode.main), int(mode.sub))
        if mode not in SUPPORTED_MODES:
            self._say(SEVERITY_CRITICAL, f"Switching to {mode_name(mode)} is not supported by this SITL")
            return TEMPORARILY_REJECTED
        if mode == OFFBOARD and self.armed and not self.offboard_alive(now):
            self._say(SEVERITY_CRITICAL, "Switching to Offboard is currently not available")
            return TEMPORARILY_REJECTED
        self.mode = mode
        self.failsafe_active = False
        return ACCEPTED

    def arm(self, now: float, landed: bool) -> int:
        """COMPONENT_ARM_DISARM param1 = 1: returns the MAV_RESULT."""
        if self.armed:
            return ACCEPTED
        if not self.ready_to_arm(now):
            self._say(SEVERITY_CRITICAL, "Arming denied: no offboard setpoint stream")
            return TEMPORARILY_REJECTED
        self.armed = True
        self.failsafe_active = False
        self._armed_at = now
        self._took_off = not landed
        self._touchdown_at = None
        self._say(SEVERITY_INFO, "Armed by external command")
        return ACCEPTED

    def disarm(self, now: float, landed: bool, forced: bool = False, reason: str = "external command") -> int:
        """COMPONENT_ARM_DISARM param1 = 0 (forced with param2 = 21196): returns the MAV_RESULT.

        As PX4: refused while flying unless forced.
        """
        if not self.armed:
            return ACCEPTED
        if not landed and not forced:
            self._say(SEVERITY_CRITICAL, "Disarming denied: not landed")
            return TEMPORARILY_REJECTED
        self._disarm(reason)
        return ACCEPTED

    def _disarm(self, reason: str) -> None:
        self.armed = False
        self.disarm_reason = reason
        if self.failsafe_active:
            self.mode = AUTO_LOITER  # back at rest, as after boot
        self.failsafe_active = False
        self._say(SEVERITY_INFO, f"Disarmed by {reason}")

    # -- time -----------------------------------------------------------------------------------------------
    def update(self, now: float, landed: bool) -> None:
        """Advance the state machine to ``now`` [s]: offboard-loss failsafe and auto-disarm."""
        if not self.armed:
            return
        if self.mode == OFFBOARD and self.offboard_lost(now):
            self._failsafe(now, landed)
            if not self.armed:
                return
        if not landed:
            self._took_off = True
            self._touchdown_at = None
            return
        if not self._took_off:
            if 0.0 <= self.params.disarm_preflight <= now - self._armed_at:  # negative: off (PX4)
                self._disarm("auto preflight disarming")
            return
        if self._touchdown_at is None:
            self._touchdown_at = now
        elif 0.0 <= self.params.disarm_land <= now - self._touchdown_at:  # negative: off (PX4)
            self._disarm("landing")

    def _failsafe(self, now: float, landed: bool) -> None:
        action = self.params.failsafe
        self.failsafe_active = True
        if action is FailsafeAction.DISARM:
            self._say(SEVERITY_CRITICAL, "Failsafe activated: no offboard signal, disarming")
            self._disarm("failsafe")
            return
        target = {FailsafeAction.RTL: AUTO_RTL, FailsafeAction.HOLD: AUTO_LOITER}.get(action, AUTO_LAND)
        label = {AUTO_RTL: "Return", AUTO_LOITER: "Hold", AUTO_LAND: "Land"}[target]
        self._say(SEVERITY_CRITICAL, f"Failsafe activated: no offboard signal, activating {label}")
        self.mode = target

    def _say(self, severity: int, text: str) -> None:
        self.texts.append((severity, text))
