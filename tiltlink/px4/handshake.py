"""PX4's offboard handshake (OFFBOARD, arm, disarm, land) as a pure state machine over a command channel.

One ``Handshake`` runs one ``Step``: wait for its precondition (the set-point stream for OFFBOARD, pre-flight
checks for arm, the land detector for disarm), send its command, retry it until an acknowledgement comes, then
wait for the vehicle's own report (mode, arming state) to confirm it. The machine reads no clock and opens no
socket: ``step(now, report, acks)`` is given the time, what the vehicle reports and the acknowledgements that
arrived, and returns what to do (``SendCommand``) and how it ended (``Succeeded`` / ``Failed``). A link implements
only the ``CommandChannel``; ``tiltlink.link.handshake_driver`` runs the machine while the bridge keeps streaming.

PX4 facts it relies on (the same for MAVLink COMMAND_LONG and uORB ``vehicle_command``, which share MAVLink's
numbering): OFFBOARD is ``DO_SET_MODE`` (176) with param1 1 (custom mode enabled), param2 6 (PX4 main mode
OFFBOARD), and PX4 accepts it only while set points arrive faster than 2 Hz; arming is ``COMPONENT_ARM_DISARM``
(400) param1 1 (0 disarms), answered TEMPORARILY_REJECTED while the land detector does not see the vehicle on the
ground (disarm) or the checks fail (arm), the reason in a status text; ``NAV_LAND`` (21) with NaN position
lands where the vehicle is. An accepted command shows in the next mode report (MAVLink's 1 Hz HEARTBEAT, uORB's
``vehicle_status`` at about 2 Hz). Every command here is idempotent: a repeated OFFBOARD or arm is ACCEPTED.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

CMD_NAV_LAND = 21
CMD_DO_SET_MODE = 176
CMD_COMPONENT_ARM_DISARM = 400
#: DO_SET_MODE param1: MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MODE_FLAG_CUSTOM_MODE_ENABLED = 1
#: PX4's main mode of OFFBOARD (DO_SET_MODE param2; bits 16-23 of HEARTBEAT custom_mode)
PX4_MAIN_MODE_OFFBOARD = 6


class MavResult(enum.IntEnum):
    """A command's result (MAV_RESULT; uORB ``vehicle_command_ack.result`` uses the same numbers)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6


def result_name(result: int) -> str:
    """``ACCEPTED``, ``DENIED``, ... or the number when PX4 sent one this table does not know."""
    try:
        return MavResult(result).name
    except ValueError:
        return str(result)


@dataclass(frozen=True)
class HandshakeTiming:
    """Every number of the handshake [s unless said].

    Tries: a try is lost when the command or its ack is, so at a loss ``L`` each way a command fails with
    ``(1 - (1 - L)**2) ** command_tries``: 0.5 % at 30 % loss, 0.03 % at 20 % (8 tries of 0.5 s, 4 s in all;
    loopback and radio round trips are far shorter than 0.5 s). Confirmation: five 1 Hz heartbeats, so a link
    losing 40 % of its telemetry (all of 3 heartbeats lost in 6 % of waits, of 5 in 1 %) does not turn a done
    command into an error.
    """

    command_timeout: float = 0.5  #: wait for one try's acknowledgement
    command_tries: int = 8
    confirm_timeout: float = 5.0  #: for the vehicle's report to show an accepted command
    stream_setpoints: int = 3  #: set points sent (while this step waits) before asking for OFFBOARD
    stream_timeout: float = 5.0  #: for those set points, else NO_SETPOINT_SET
    ready_timeout: float = 5.0  #: for pre-flight checks to pass before arming (then it asks anyway)
    landed_timeout: float = 5.0  #: for the land detector before disarming, and for retrying TEMPORARILY_REJECTED
    rejected_pause: float = 0.3  #: between a TEMPORARILY_REJECTED and the next try
    poll: float = 0.002  #: the driver's ``tick`` wait between two steps of the machine
    heard_within: float = 2.0  #: a vehicle report younger than this: the vehicle hears us (for a timeout's hint)


TIMING = HandshakeTiming()


@dataclass(frozen=True)
class VehicleReport:
    """What the vehicle reports now, in PX4's terms (None: this wire does not say)."""

    offboard: bool
    armed: bool
    #: in PX4's AUTO.LAND mode
    landing: bool
    #: the land detector: True on the ground
    landed: bool | None
    #: pre-flight checks pass
    ready: bool | None
    #: set points the link has sent so far
    setpoints: int
    #: [s] since the newest report (inf before the first)
    report_age: float
    #: the mode for messages, e.g. ``custom_mode 0x00060000`` or ``nav_state 14 OFFBOARD``
    mode: str = ""
    #: the vehicle's newest status text ("" if none), the reason PX4 gives for a refusal
    said: str = ""


@dataclass(frozen=True)
class CommandAck:
    command: int
    result: int


def take_acks(newest: dict[int, int]) -> tuple[CommandAck, ...]:
    """The acknowledgements a wire collected (command -> newest result), emptying the store: each is reported once."""
    if not newest:
        return ()
    out = tuple(CommandAck(command, result) for command, result in newest.items())
    newest.clear()
    return out


class CommandChannel(Protocol):
    """What a wire gives the handshake: send a command, the acknowledgements since the last call, the report."""

    #: who answers, for messages: ``system 1 on udpin:127.0.0.1:14540``
    peer: str

    def send_command(self, command: int, params: Sequence[float], attempt: int) -> None:
        """Send command ``command`` (MAV_CMD numbering) with up to 7 params; ``attempt`` counts its tries from 0."""
        ...

    def receive_acks(self) -> Sequence[CommandAck]:
        """The acknowledgements that arrived since the last call (each returned once)."""
        ...

    def report(self) -> VehicleReport: ...


class Needs(enum.Enum):
    """What a step waits for before it sends its command."""

    NOTHING = "nothing"
    STREAM = "the set-point stream"  # required: NO_SETPOINT_SET after stream_timeout
    READY = "pre-flight checks to pass"  # waited for up to ready_timeout, then asked anyway
    LANDED = "the land detector to see the vehicle on the ground"  # up to landed_timeout, then asked anyway


@dataclass(frozen=True)
class Step:
    """One handshake step: its command and how PX4 shows that it happened."""

    name: str  #: "OFFBOARD", "arm", ...
    command: int
    params: tuple[float, ...]
    needs: Needs
    confirmed: Callable[[VehicleReport], bool]
    shows: str  #: what the report shows once done, for messages
    unconfirmed: str  #: the result name when the report never shows it
    remedy: str  #: said when PX4 refuses
    retry_rejected: bool = False  #: retry TEMPORARILY_REJECTED for ``landed_timeout`` (disarm after touchdown)


def _offboard(r: VehicleReport) -> bool:
    return r.offboard


def _armed(r: VehicleReport) -> bool:
    return r.armed


def _disarmed(r: VehicleReport) -> bool:
    return not r.armed


def _landing(r: VehicleReport) -> bool:
    return r.landing or r.landed is True


OFFBOARD = Step(
    "OFFBOARD", CMD_DO_SET_MODE, (float(MODE_FLAG_CUSTOM_MODE_ENABLED), float(PX4_MAIN_MODE_OFFBOARD), 0.0),
    Needs.STREAM, _offboard, "OFFBOARD", "MODE_NOT_ENTERED",
    "PX4 needs a live set-point stream and a local position estimate.",
)  # fmt: skip
ARM = Step(
    "arm", CMD_COMPONENT_ARM_DISARM, (1.0,), Needs.READY, _armed, "armed", "NOT_ARMED",
    "Pre-flight checks failing or no set-point stream.",
)  # fmt: skip
DISARM = Step(
    "disarm", CMD_COMPONENT_ARM_DISARM, (0.0,), Needs.LANDED, _disarmed, "disarmed", "STILL_ARMED",
    "Its land detector does not see the vehicle on the ground; it disarms itself after touchdown (COM_DISARM_LAND).",
    retry_rejected=True,
)  # fmt: skip
LAND = Step(
    "land", CMD_NAV_LAND, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan), Needs.NOTHING, _landing,
    "AUTO.LAND or on the ground", "MODE_NOT_ENTERED", "PX4 lands only with a position estimate.",
)  # fmt: skip
STEPS = {s.name: s for s in (OFFBOARD, ARM, DISARM, LAND)}


@dataclass(frozen=True)
class SendCommand:
    command: int
    params: tuple[float, ...]
    attempt: int


@dataclass(frozen=True)
class Succeeded:
    step: str
    acknowledged: bool  #: False when the report showed it done before any acknowledgement arrived


@dataclass(frozen=True)
class Failed:
    """``result`` names the failure MAVSDK style (TIMEOUT, COMMAND_DENIED, NO_SETPOINT_SET, NOT_ARMED, ...)."""

    result: str
    message: str


Action = SendCommand | Succeeded | Failed


class Phase(enum.Enum):
    PRECONDITION = "precondition"
    COMMAND = "command"
    PAUSE = "pause"
    CONFIRM = "confirm"
    DONE = "done"


class Handshake:
    """Runs one ``Step``: call ``step(now, report, acks)`` until it returns ``Succeeded`` or ``Failed``.

    ``now`` [s] on any monotonic clock; ``acks``: what arrived since the previous call. The outcome stays in
    ``outcome`` and later calls return nothing.
    """

    def __init__(self, step: Step, timing: HandshakeTiming = TIMING, peer: str = "the vehicle") -> None:
        self.spec = step
        self.timing = timing
        self.peer = peer
        self.phase = Phase.PRECONDITION
        self.outcome: Succeeded | Failed | None = None
        self._t0: float | None = None  # when the step began
        self._setpoints0 = 0
        self._t_first_send = 0.0  # the first try of the first series: the TEMPORARILY_REJECTED window starts
        self._t_phase = 0.0  # when the current phase (try, pause, confirmation) began
        self._attempt = 0  # tries of the current series
        self._last: VehicleReport | None = None

    def step(self, now: float, report: VehicleReport, acks: Sequence[CommandAck] = ()) -> tuple[Action, ...]:
        if self.outcome is not None:
            return ()
        self._last = report
        if self._t0 is None:
            self._t0, self._setpoints0 = now, report.setpoints
        if self.phase is Phase.PRECONDITION:
            return self._precondition(now, report)
        if self.phase is Phase.COMMAND:
            return self._command(now, report, acks)
        if self.phase is Phase.PAUSE:
            return self._send(now, first=False) if now - self._t_phase >= self.timing.rejected_pause else ()
        return self._confirm(now, report)

    # -- phases ------------------------------------------------------------------------------------------
    def _precondition(self, now: float, r: VehicleReport) -> tuple[Action, ...]:
        t, needs = self.timing, self.spec.needs
        waited = now - (self._t0 or now)
        if needs is Needs.STREAM:
            streamed = r.setpoints - self._setpoints0
            if streamed >= t.stream_setpoints:
                return self._send(now, first=True)
            if waited >= t.stream_timeout:
                return self._fail(
                    "NO_SETPOINT_SET",
                    f"{self.spec.name}: {streamed} set points sent in {t.stream_timeout:g} s, PX4 needs a live "
                    f"stream (at least {t.stream_setpoints} here) before it switches: no valid telemetry to "
                    "compute them from?",
                )
            return ()
        if needs is Needs.READY and r.ready is False and waited < t.ready_timeout:
            return ()
        if needs is Needs.LANDED and r.landed is not True and waited < t.landed_timeout:
            return ()
        return self._send(now, first=True)

    def _send(self, now: float, first: bool) -> tuple[Action, ...]:
        if first:
            self._t_first_send = now
        self._attempt = 1
        self.phase, self._t_phase = Phase.COMMAND, now
        return (SendCommand(self.spec.command, self.spec.params, 0),)

    def _command(self, now: float, r: VehicleReport, acks: Sequence[CommandAck]) -> tuple[Action, ...]:
        spec, t = self.spec, self.timing
        final = [a.result for a in acks if a.command == spec.command and a.result != MavResult.IN_PROGRESS]
        if final:
            result = final[-1]
            if result == MavResult.ACCEPTED:
                if spec.confirmed(r):
                    return self._succeed(acknowledged=True)
                self.phase, self._t_phase = Phase.CONFIRM, now
                return ()
            if (
                result == MavResult.TEMPORARILY_REJECTED
                and spec.retry_rejected
                and now - self._t_first_send < t.landed_timeout
            ):
                self.phase, self._t_phase = Phase.PAUSE, now
                return ()
            return self._refused(result, r)
        if spec.confirmed(r):  # done but its acks lost (or done before): the report says so
            return self._succeed(acknowledged=False)
        if now - self._t_phase < t.command_timeout:
            return ()
        if self._attempt < t.command_tries:
            attempt = self._attempt
            self._attempt += 1
            self._t_phase = now
            return (SendCommand(spec.command, spec.params, attempt),)
        hint = (
            "Its reports do arrive: a link losing many frames, or an autopilot ignoring the command?"
            if r.report_age < t.heard_within
            else "Is the target system id right?"
        )
        return self._fail(
            "TIMEOUT",
            f"{spec.name}: command {spec.command} got no acknowledgement from {self.peer} after "
            f"{t.command_tries} tries of {t.command_timeout:g} s. {hint}",
        )

    def _confirm(self, now: float, r: VehicleReport) -> tuple[Action, ...]:
        if self.spec.confirmed(r):
            return self._succeed(acknowledged=True)
        if now - self._t_phase < self.timing.confirm_timeout:
            return ()
        return self._fail(
            self.spec.unconfirmed,
            f"{self.spec.name} was accepted but the vehicle's report does not show {self.spec.shows} after "
            f"{self.timing.confirm_timeout:g} s (now {r.mode or 'no report'}).",
        )

    # -- outcomes ----------------------------------------------------------------------------------------
    def _refused(self, result: int, r: VehicleReport) -> tuple[Action, ...]:
        spec = self.spec
        checks = ", pre-flight checks failing" if r.ready is False else ""
        said = f' The autopilot said: "{r.said}".' if r.said else ""
        return self._fail(
            "COMMAND_DENIED",
            f"the autopilot refused the {spec.name} command ({result_name(result)}; "
            f"now {r.mode or 'no report'}{checks}). {spec.remedy}{said}",
        )

    def _succeed(self, acknowledged: bool) -> tuple[Action, ...]:
        self.phase = Phase.DONE
        self.outcome = Succeeded(self.spec.name, acknowledged)
        return (self.outcome,)

    def _fail(self, result: str, message: str) -> tuple[Action, ...]:
        self.phase = Phase.DONE
        self.outcome = Failed(result, message)
        return (self.outcome,)


__all__ = [
    "ARM",
    "CMD_COMPONENT_ARM_DISARM",
    "CMD_DO_SET_MODE",
    "CMD_NAV_LAND",
    "DISARM",
    "LAND",
    "OFFBOARD",
    "PX4_MAIN_MODE_OFFBOARD",
    "STEPS",
    "TIMING",
    "Action",
    "CommandAck",
    "CommandChannel",
    "Failed",
    "Handshake",
    "HandshakeTiming",
    "MavResult",
    "Needs",
    "Phase",
    "SendCommand",
    "Step",
    "Succeeded",
    "VehicleReport",
    "result_name",
    "take_acks",
]
