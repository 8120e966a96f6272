"""The stages of one flight and the one table of how it moves between them: ``advance(stage, event)``, pure.

::

    PRESTREAM -ARMED-> FLYING -TOUCHDOWN-> LANDED -DISARMED-> DONE
    FLYING -AUTOPILOT_DISARMED-> DONE                  PX4's land detector disarmed it at touchdown
    PRESTREAM, FLYING -RESTART-> PRESTREAM             lost before flying, or a simulator lost: a new link
    FLYING, LOST, RESUME -LOST-> LOST                  --reconnect: control lost mid-flight
    LOST -TELEMETRY_BACK-> RESUME -RESUMED-> FLYING    --reconnect: the mission goes on

What the stages mean for a control cycle: `CONTROLLED` ones compute control, the others send the idle set
point, and ``LOST`` sends nothing (the autopilot's failsafe has the vehicle). Against a simulator the bridge is
the autopilot: the vehicle is armed exactly while ``FLYING`` (`simulator_armed`). Any pair not in
`TRANSITIONS` is refused with `IllegalTransition`: e.g. a loss after landing does not start a new flight.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from types import MappingProxyType


class Stage(enum.StrEnum):
    PRESTREAM = "prestream"  # set points streamed, not yet flying (connect, handshake)
    FLYING = "flying"  # the mission, or the way down after an interrupt
    LOST = "lost"  # --reconnect: control lost mid-flight; nothing is sent until the vehicle's telemetry is back
    RESUME = "resume"  # --reconnect: holding where the vehicle is until OFFBOARD is back, then FLYING again
    LANDED = "landed"  # on the ground: disarming (or, against a simulator, motors stopping)
    DONE = "done"  # disarmed: the flight is over


class Event(enum.StrEnum):
    ARMED = "armed"  # the handshake is done and the vehicle armed
    RESTART = "restart"  # the peer was lost before flying, or a simulator was lost: a new link, from the start
    LOST = "lost"  # --reconnect: control was lost mid-flight (telemetry stale or the peer silent)
    TELEMETRY_BACK = "telemetry back"  # valid fresh telemetry again after a loss
    RESUMED = "resumed"  # airborne and in OFFBOARD again: the mission goes on
    TOUCHDOWN = "touchdown"  # the mission (or the landing after an interrupt) reached the ground
    AUTOPILOT_DISARMED = "autopilot disarmed"  # the autopilot disarmed after touchdown (COM_DISARM_LAND)
    DISARMED = "disarmed"  # the bridge disarmed the vehicle (or stopped the simulator's motors)


TRANSITIONS: Mapping[tuple[Stage, Event], Stage] = MappingProxyType(
    {
        (Stage.PRESTREAM, Event.ARMED): Stage.FLYING,
        (Stage.PRESTREAM, Event.RESTART): Stage.PRESTREAM,
        (Stage.FLYING, Event.RESTART): Stage.PRESTREAM,
        (Stage.FLYING, Event.LOST): Stage.LOST,
        (Stage.FLYING, Event.TOUCHDOWN): Stage.LANDED,
        (Stage.FLYING, Event.AUTOPILOT_DISARMED): Stage.DONE,
        (Stage.LOST, Event.LOST): Stage.LOST,
        (Stage.LOST, Event.TELEMETRY_BACK): Stage.RESUME,
        (Stage.RESUME, Event.LOST): Stage.LOST,
        (Stage.RESUME, Event.RESUMED): Stage.FLYING,
        (Stage.LANDED, Event.DISARMED): Stage.DONE,
    }
)

#: the stages whose cycles compute control (others send the idle set point, LOST sends nothing)
CONTROLLED = frozenset({Stage.FLYING, Stage.RESUME})


class IllegalTransition(ValueError):
    """An event that cannot happen in a stage (a bug in the flight sequence, never a vehicle condition)."""


def advance(stage: Stage, event: Event) -> Stage:
    """The stage after ``event`` in ``stage`` (`TRANSITIONS`); IllegalTransition for any other pair."""
    try:
        return TRANSITIONS[(stage, event)]
    except KeyError:
        raise IllegalTransition(f"{event.value!r} cannot happen while {stage.value}") from None


def simulator_armed(stage: Stage) -> bool:
    """Against a simulator (the bridge is its autopilot): whether the vehicle is armed in ``stage``."""
    return stage is Stage.FLYING


__all__ = ["CONTROLLED", "TRANSITIONS", "Event", "IllegalTransition", "Stage", "advance", "simulator_armed"]
