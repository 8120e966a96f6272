"""What the bridge knows about a vehicle, whatever the wire (MAVLink, Zenoh, XRCE-DDS), as small parts.

A link connects to one vehicle and says whether it is still alive (`VehicleConnection`), keeps its newest state in
the paper's frames and what the autopilot reports of itself (`VehicleStatus`), carries the set points its pure
encoder computes (`SetpointLink`, `Encoder`: ``tiltlink.link.encoder.SetpointEncoder``), runs PX4's handshake steps
(`OffboardSteps`), offers the autopilot's parameters where the wire has them (`ParameterAccess`) and hands its
frames to the flight log one way (`WireSource`). `VehicleLink` is all of them; code that needs one part takes
that part. Implementations: ``tiltlink.link.mavlink.MavlinkLink``, ``tiltlink.link.zenoh.vehicle.ZenohLink``,
``tiltlink.link.xrce.vehicle.XrceLink``.

Waiting inside a link (for an acknowledgement, a mode change) never blocks the set-point stream: the link calls
the bridge's ``tick(timeout)`` instead of sleeping; ``tick`` polls the link and sends set points when due, as PX4
needs proof of life all the time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Protocol

from tiltlink.control.controller import ControlOutput
from tiltlink.link.encoder import Commands
from tiltlink.link.state import TelemetryState
from tiltlink.px4.units import AllocatorUnits
from tiltlink.wire.frames import Quat
from tiltlink.wire.record import WireEvent

#: the bridge's "poll the link for up to ``timeout`` [s] and keep streaming" callback
Tick = Callable[[float], None]


class VehicleConnection(Protocol):
    """One vehicle (autopilot or simulator) on one connection, and its liveness. Times [s] on the monotonic clock."""

    url: str
    #: the peer is a simulator: the bridge is the autopilot (arms itself, one set point per simulator step)
    simulator: bool
    #: every sample carries the peer's step time in ``telemetry.t_clock``: in lockstep one cycle per new step time
    lockstep_clock: bool
    #: what ``open`` waits for, said while it waits ("a heartbeat from system 1")
    waiting_for: str
    #: what telemetry the link needs from the vehicle, said when none arrives
    telemetry_needed: str
    #: messages from other systems, counted and dropped
    ignored: int

    def open(self, timeout: float) -> str:
        """Connect and wait for the vehicle; returns a line saying who answered. Raises LinkError/HeartbeatTimeout."""
        ...

    def close(self) -> None: ...

    def poll(self, timeout: float) -> int:
        """Receive what is pending (waiting up to ``timeout`` for the first data), update the telemetry; returns
        the number of accepted messages."""
        ...

    def take_until(self, end: float) -> int:
        """Real time, between control deadlines: sleep until ``end`` [s], then take what arrived meanwhile, every
        sample in arrival order and judged by the time it arrived (a link that cannot tell that time takes each
        sample as it arrives instead); returns the number of accepted messages."""
        ...

    def request_telemetry(self, rate_hz: float, tick: Tick) -> list[str]:
        """Ask for attitude and position telemetry at ``rate_hz``; returns warnings (refused, unanswered)."""
        ...

    def keepalive(self) -> None:
        """Our own proof of life to the vehicle (called about once a second)."""
        ...

    def check_alive(self, now: float, timeout: float) -> None:
        """Raise PeerLost when the vehicle gave no proof of life for more than ``timeout``."""
        ...

    def mark_alive(self, now: float) -> None:
        """Count ``now`` as proof of life (after a connect)."""
        ...

    def rates(self, min_count: int = 5) -> dict[str, float]:
        """Measured arrival rates [Hz] per message name."""
        ...

    def rates_report(self, requested_hz: float) -> str:
        """One line: the telemetry the bridge uses, as received, against what was asked for."""
        ...


class VehicleStatus(Protocol):
    """The vehicle's newest state (``telemetry``, in the paper's frames) and what the autopilot says of itself."""

    telemetry: TelemetryState

    @property
    def armed(self) -> bool: ...

    @property
    def offboard(self) -> bool: ...

    @property
    def status_count(self) -> int:
        """How many reports of the vehicle's state (armed, mode) arrived so far (MAVLink: its heartbeats)."""
        ...

    @property
    def airborne(self) -> bool | None:
        """The autopilot's land detector: True in the air (taking off, flying, landing), False on the ground,
        None when the link does not say."""
        ...

    @property
    def mode(self) -> str:
        """The vehicle's mode for messages, e.g. ``custom_mode 0x00030000``."""
        ...

    def status_texts(self) -> Sequence[tuple[str, str]]:
        """(level DEBUG/INFO/WARN/ERROR, text) the vehicle said since the last call."""
        ...


class Encoder(Protocol):
    """A controller output -> the set point of one output mode; pure (``tiltlink.link.encoder.SetpointEncoder``)."""

    def commands(self, out: ControlOutput) -> Commands:
        """The set point for one controller output (finite, in range)."""
        ...

    def idle(self) -> Commands:
        """The set point on the ground / disarmed."""
        ...

    def hold(self, last: Commands, q: Quat, hover_force: float) -> Commands:
        """What the safety gate holds after the last safe command ``last`` at attitude ``q`` (body FLU -> NWU),
        with hover thrust ``hover_force`` [N]."""
        ...

    def use_units(self, units: AllocatorUnits) -> None:
        """Normalize thrust (and torque-thrust's torques) with PX4's units from its own CA_ROTOR*."""
        ...


class SetpointLink(Protocol):
    """Set points out: ``encoder`` computes them, ``send_setpoint`` packs and sends them."""

    @property
    def encoder(self) -> Encoder: ...

    def send_setpoint(self, commands: Commands, time_usec: int, armed: bool) -> None: ...


class OffboardSteps(Protocol):
    """PX4's handshake steps, each waiting through the bridge's ``tick``; raise ``OffboardError``."""

    def start_offboard(self, tick: Tick) -> None: ...

    def arm(self, tick: Tick) -> None: ...

    def disarm(self, tick: Tick) -> None: ...


class ParameterService(Protocol):
    """The autopilot's parameters by name: int for integer parameters, float else. Raises
    ``tiltlink.link.errors.ParamMissing`` (no such parameter) or ``ParamError`` (no answer, bad echo)."""

    def get(self, name: str) -> float | int: ...

    def get_many(self, names: Iterable[str]) -> dict[str, float | int]:
        """Several at once (pipelined where the protocol allows); the same errors as ``get``."""
        ...

    def set(self, name: str, value: float | int) -> float | int:
        """Set and return the value the autopilot echoed (checked equal, same type)."""
        ...


class ParameterAccess(Protocol):
    """The autopilot's parameters where the wire has them."""

    def parameters(self, tick: Tick | None) -> ParameterService | None:
        """The autopilot's parameters (waiting through ``tick``), or None when this link has no parameter
        service (Zenoh, a simulator)."""
        ...


class WireSource(Protocol):
    """A link's frames for the flight log, one way: the link queues them (``tiltlink.link.wire_tap``), the bridge
    drains them after each set point."""

    def record_wire(self) -> None:
        """From now on queue every frame received or sent, undecoded, for ``drain_records`` (``WireTap``)."""
        ...

    def drain_records(self) -> list[WireEvent]:
        """The frames queued since the last call, decoded now (after the set point is out); [] when not recording."""
        ...

    @property
    def wire_dropped(self) -> int:
        """Frames not recorded because the queue was full (never while the bridge drains every poll)."""
        ...


class VehicleLink(VehicleConnection, VehicleStatus, SetpointLink, OffboardSteps, ParameterAccess, WireSource, Protocol):
    """Every part: what the bridge's flight holds (``tiltlink.bridge``)."""


__all__ = [
    "Commands",
    "Encoder",
    "OffboardSteps",
    "ParameterAccess",
    "ParameterService",
    "SetpointLink",
    "Tick",
    "VehicleConnection",
    "VehicleLink",
    "VehicleStatus",
    "WireSource",
]
