"""PX4's commands over uORB topics: the ``CommandChannel`` of ``tiltlink.px4.handshake`` for every wire that
carries PX4's uORB messages (its Zenoh bridge; its XRCE-DDS bridge has the same three messages).

A command goes out as one ``vehicle_command`` (MAV_CMD numbering, ``from_external`` true so PX4's commander
treats it as a ground station's), its answer comes back as ``vehicle_command_ack`` (MAV_RESULT numbering), and
``vehicle_status`` reports the result: ``arming_state`` 2 armed, ``nav_state`` 14 OFFBOARD, 18 AUTO.LAND,
``pre_flight_checks_pass``; ``vehicle_land_detected.landed`` is the land detector. A wire gives the channel a
``publish(values)`` that packs ``vehicle_command`` from its field values in PX4's order
(``vehicle_command_fields``) and the state its decoder keeps (``UorbVehicleState``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Protocol

from tiltlink.px4.handshake import CommandAck, VehicleReport, take_acks
from tiltlink.wire.uorb.values import ARMING_STATE_ARMED, NAV_STATE_AUTO_LAND, NAV_STATE_OFFBOARD

#: our ids in vehicle_command's source fields, as a ground station's (as the MAVLink link's)
SOURCE_SYSTEM, SOURCE_COMPONENT = 255, 190

#: vehicle_command's field values in PX4's order (timestamp, param1..7, command, target_system, target_component,
#: source_system, source_component, confirmation, from_external)
CommandFields = tuple[int | float | bool, ...]


def vehicle_command_fields(
    command: int, params: Sequence[float], target_system: int, confirmation: int
) -> CommandFields:
    """One ``vehicle_command`` to component 1 of ``target_system``; up to 7 params, the rest 0."""
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    return (0, *p[:7], command, target_system, 1, SOURCE_SYSTEM, SOURCE_COMPONENT, min(confirmation, 255), True)


class UorbStatus(Protocol):
    arming_state: int
    nav_state: int
    pre_flight_checks_pass: bool


class UorbVehicleState(Protocol):
    """What the wire's decoder keeps of PX4's reports (``tiltlink.link.uorb_telemetry.UorbTelemetry`` does)."""

    status: UorbStatus
    #: vehicle_status messages received so far
    n_status: int
    #: vehicle_land_detected.landed (None before the first)
    landed: bool | None
    #: command -> the newest vehicle_command_ack result
    acks: dict[int, int]


class UorbCommandChannel:
    """The command channel over ``publish`` (sends one ``vehicle_command``) and ``state`` (what arrived).

    ``peer`` names the vehicle in messages; ``setpoints()`` counts the set points the link sent; ``mode()``
    describes the mode for messages (``nav_state 14 OFFBOARD``).
    """

    def __init__(
        self,
        publish: Callable[[CommandFields], None],
        state: UorbVehicleState,
        target_system: int,
        peer: str,
        setpoints: Callable[[], int],
        mode: Callable[[], str],
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.publish = publish
        self.state = state
        self.target_system = target_system
        self.peer = peer
        self.setpoints = setpoints
        self.mode = mode
        self.clock = clock
        self._n_status = state.n_status
        self._t_status = -math.inf if state.n_status == 0 else clock()  # reports came before: count them fresh

    def send_command(self, command: int, params: Sequence[float], attempt: int) -> None:
        self.publish(vehicle_command_fields(command, params, self.target_system, attempt))

    def receive_acks(self) -> Sequence[CommandAck]:
        return take_acks(self.state.acks)

    def report(self) -> VehicleReport:
        st = self.state
        now = self.clock()
        if st.n_status != self._n_status:
            self._n_status, self._t_status = st.n_status, now
        status = st.status
        return VehicleReport(
            offboard=status.nav_state == NAV_STATE_OFFBOARD,
            armed=status.arming_state == ARMING_STATE_ARMED,
            landing=status.nav_state == NAV_STATE_AUTO_LAND,
            landed=st.landed,
            ready=bool(status.pre_flight_checks_pass) if st.n_status else None,
            setpoints=self.setpoints(),
            report_age=now - self._t_status,
            mode=self.mode(),
        )


__all__ = [
    "SOURCE_COMPONENT",
    "SOURCE_SYSTEM",
    "CommandFields",
    "UorbCommandChannel",
    "UorbStatus",
    "UorbVehicleState",
    "vehicle_command_fields",
]
