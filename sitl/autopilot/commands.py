"""COMMAND_LONG / COMMAND_INT as PX4 answers them: one handler per MAV_CMD in :data:`HANDLERS`; any other
command is acknowledged MAV_RESULT_UNSUPPORTED (and counted). Every handler sends its COMMAND_ACK before what
the command asks for (MESSAGE_INTERVAL, AUTOPILOT_VERSION, a stream's message), as PX4 does."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol, TypeAlias

from sitl.autopilot.common import (
    AUTOPILOT_VERSION,
    CMD_ARM_DISARM,
    CMD_DO_SET_MODE,
    CMD_GET_HOME_POSITION,
    CMD_GET_MESSAGE_INTERVAL,
    CMD_NAV_LAND,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_TAKEOFF,
    CMD_REQUEST_AUTOPILOT_CAPABILITIES,
    CMD_REQUEST_MESSAGE,
    CMD_SET_MESSAGE_INTERVAL,
    HOME_POSITION,
    MESSAGE_INTERVAL,
    finite,
    msg_id,
    quat_ned,
    vec_ned,
)
from sitl.autopilot.streams import Telemetry
from sitl.dynamics import State, Vehicle
from sitl.px4 import modes as pm
from sitl.px4.control import RateControl, yaw_of
from sitl.px4.navigator import Navigator
from tiltlink.wire.mavlink import mavlink

__all__ = ["HANDLERS", "CommandMessage", "CommandTarget", "handle_command", "send_autopilot_version"]

FORCE_MAGIC = 21196.0
"""COMPONENT_ARM_DISARM param2 that forces a disarm in the air."""
CAP_SET_ACTUATOR_TARGET = 1024  # MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET (now RESERVED3 in common.xml)

CommandMessage: TypeAlias = "mavlink.MAVLink_command_long_message | mavlink.MAVLink_command_int_message"


class CommandTarget(Protocol):
    """What the handlers act on (``AutopilotCore``)."""

    t: float
    """Simulated time [s]."""
    profile: str
    commander: pm.Commander
    vehicle: Vehicle
    rate_ctrl: RateControl
    navigator: Navigator
    telemetry: Telemetry
    counters: dict[str, int]

    @property
    def estimate(self) -> State:
        """The state PX4's estimator reports (the navigator plans from it)."""
        ...

    def ack(self, msg: CommandMessage, command: int, result: int) -> None:
        """COMMAND_ACK to the sender of ``msg``."""
        ...

    def count(self, kind: str, detail: str = "") -> None:
        """Count a refused input; the first of each kind is reported (stderr and STATUSTEXT)."""
        ...

    def landed(self) -> bool:
        """What the commander takes for landed."""
        ...


Handler: TypeAlias = Callable[[CommandTarget, CommandMessage, int, list[float]], None]
"""(autopilot, message, command id, [param1..param4]) -> None; sends the ACK itself."""


def handle_command(ap: CommandTarget, msg: CommandMessage) -> None:
    """Act on one COMMAND_LONG / COMMAND_INT addressed to this autopilot."""
    cmd = int(msg.command)
    handler = HANDLERS.get(cmd)
    if handler is None:
        ap.ack(msg, cmd, pm.UNSUPPORTED)
        ap.count("unsupported command (acknowledged UNSUPPORTED)", f"MAV_CMD {cmd}")
        return
    handler(ap, msg, cmd, [msg.param1, msg.param2, msg.param3, msg.param4])


def _arm_disarm(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    landed = ap.landed()
    if p[0] == 1.0:
        result = ap.commander.arm(ap.t, landed)
        if result == pm.ACCEPTED:
            ap.rate_ctrl.reset()
    elif p[0] == 0.0:
        result = ap.commander.disarm(ap.t, landed, forced=p[1] == FORCE_MAGIC)
    else:
        result = pm.DENIED
    ap.ack(msg, cmd, result)


def _do_set_mode(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    if not finite(p[0], p[1], p[2]) or not int(p[0]) & pm.FLAG_CUSTOM_MODE_ENABLED:
        ap.ack(msg, cmd, pm.DENIED)
        return
    ap.ack(msg, cmd, ap.commander.set_mode(pm.Mode(int(p[1]), int(p[2])), ap.t))


def _nav_land(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    ap.ack(msg, cmd, ap.commander.set_mode(pm.AUTO_LAND, ap.t))


def _nav_takeoff(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    """MAV_CMD_NAV_TAKEOFF: param4 yaw [deg], param7 altitude [m AMSL] (COMMAND_INT: z), NaN for defaults.

    As PX4: a switch to AUTO.TAKEOFF, accepted armed or not; arming in it takes off."""
    alt = float(msg.z if isinstance(msg, mavlink.MAVLink_command_int_message) else msg.param7)
    yaw = math.radians(p[3]) if finite(p[3]) else math.nan
    ap.navigator.request_takeoff(alt if math.isfinite(alt) else math.nan, yaw)
    again = ap.commander.mode == pm.AUTO_TAKEOFF
    result = ap.commander.set_mode(pm.AUTO_TAKEOFF, ap.t)
    ap.ack(msg, cmd, result)
    if again and result == pm.ACCEPTED:  # a new takeoff while taking off: plan it from here
        st = ap.estimate
        ap.navigator.enter(pm.AUTO_TAKEOFF, vec_ned(st.p), vec_ned(st.v), yaw_of(quat_ned(st.q)))


def _nav_return_to_launch(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    ap.ack(msg, cmd, ap.commander.set_mode(pm.AUTO_RTL, ap.t))


def _set_message_interval(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    ap.ack(msg, cmd, ap.telemetry.set_interval(p[0], p[1]))


def _get_message_interval(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    ok = msg_id(p[0]) is not None
    ap.ack(msg, cmd, pm.ACCEPTED if ok else pm.DENIED)
    if ok:
        ap.telemetry.send_interval(int(p[0]))


def _request_message(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    if not finite(p[0], p[1]):
        ap.ack(msg, cmd, pm.DENIED)
        return
    mid = int(p[0])
    if mid == MESSAGE_INTERVAL:
        if msg_id(p[1]) is None:
            ap.ack(msg, cmd, pm.DENIED)
            return
        ap.ack(msg, cmd, pm.ACCEPTED)
        ap.telemetry.send_interval(int(p[1]))
    elif mid == AUTOPILOT_VERSION:
        ap.ack(msg, cmd, pm.ACCEPTED)
        send_autopilot_version(ap.telemetry.mav, ap.profile)
    elif mid in ap.telemetry.streams:
        ap.ack(msg, cmd, pm.ACCEPTED)
        ap.telemetry.emit(mid)
    else:
        ap.ack(msg, cmd, pm.FAILED)


def _get_home_position(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    ap.ack(msg, cmd, pm.ACCEPTED)
    ap.telemetry.emit(HOME_POSITION)


def _request_autopilot_capabilities(ap: CommandTarget, msg: CommandMessage, cmd: int, p: list[float]) -> None:
    ap.ack(msg, cmd, pm.ACCEPTED)
    send_autopilot_version(ap.telemetry.mav, ap.profile)


HANDLERS: dict[int, Handler] = {
    CMD_ARM_DISARM: _arm_disarm,
    CMD_DO_SET_MODE: _do_set_mode,
    CMD_NAV_LAND: _nav_land,
    CMD_NAV_RETURN_TO_LAUNCH: _nav_return_to_launch,
    CMD_NAV_TAKEOFF: _nav_takeoff,
    CMD_SET_MESSAGE_INTERVAL: _set_message_interval,
    CMD_GET_MESSAGE_INTERVAL: _get_message_interval,
    CMD_REQUEST_MESSAGE: _request_message,
    CMD_REQUEST_AUTOPILOT_CAPABILITIES: _request_autopilot_capabilities,
    CMD_GET_HOME_POSITION: _get_home_position,
}
"""MAV_CMD -> handler, for every command this autopilot supports."""


PX4_CAPABILITIES = 0xE8FF
"""AUTOPILOT_VERSION.capabilities of PX4 (59647, observed): MISSION_FLOAT, PARAM_FLOAT, MISSION_INT,
COMMAND_INT, PARAM_ENCODE_BYTEWISE, FTP, SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED,
FLIGHT_TERMINATION, MAVLINK2, MISSION_FENCE, MISSION_RALLY. All are claimed as PX4 does: the mission
protocol is answered (no mission; uploads refused with MAV_MISSION_UNSUPPORTED and the reason) and FTP
requests get a NAK at once (sitl.autopilot.ground), so clients fall back or fail fast instead of waiting."""


def send_autopilot_version(mav: mavlink.MAVLink, profile: str) -> None:
    """AUTOPILOT_VERSION for a profile: PX4 1.14.0 or 1.13.0, with PX4's capabilities (:data:`PX4_CAPABILITIES`;
    1.13 also SET_ACTUATOR_TARGET)."""
    caps = PX4_CAPABILITIES
    if profile == "px4-1.13":
        caps |= CAP_SET_ACTUATOR_TARGET
    version = (1 << 24) | ((14 if profile == "px4-1.14" else 13) << 16) | 0xFF  # 1.x.0 release
    mav.autopilot_version_send(caps, version, version, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)
