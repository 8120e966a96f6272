"""The flight's stages as one pure table (tiltlink.bridge.stages): every legal transition, every other refused."""

from __future__ import annotations

import itertools

import pytest

from tiltlink.bridge.stages import (
    CONTROLLED,
    TRANSITIONS,
    Event,
    IllegalTransition,
    Stage,
    advance,
    simulator_armed,
)

S, E = Stage, Event
LEGAL = {
    (S.PRESTREAM, E.ARMED): S.FLYING,
    (S.PRESTREAM, E.RESTART): S.PRESTREAM,
    (S.FLYING, E.RESTART): S.PRESTREAM,
    (S.FLYING, E.LOST): S.LOST,
    (S.FLYING, E.TOUCHDOWN): S.LANDED,
    (S.FLYING, E.AUTOPILOT_DISARMED): S.DONE,
    (S.LOST, E.LOST): S.LOST,
    (S.LOST, E.TELEMETRY_BACK): S.RESUME,
    (S.RESUME, E.LOST): S.LOST,
    (S.RESUME, E.RESUMED): S.FLYING,
    (S.LANDED, E.DISARMED): S.DONE,
}


@pytest.mark.parametrize(("stage", "event"), sorted(LEGAL))
def test_every_legal_transition(stage: Stage, event: Event) -> None:
    assert advance(stage, event) is LEGAL[(stage, event)]


def test_the_table_is_exactly_the_legal_transitions() -> None:
    assert dict(TRANSITIONS) == LEGAL


@pytest.mark.parametrize(("stage", "event"), [p for p in itertools.product(Stage, Event) if p not in LEGAL])
def test_every_other_pair_is_refused(stage: Stage, event: Event) -> None:
    with pytest.raises(IllegalTransition, match=f"while {stage.value}"):
        advance(stage, event)


def test_done_is_final_and_a_loss_on_the_ground_starts_no_new_flight() -> None:
    assert not [e for e in Event if (Stage.DONE, e) in TRANSITIONS]
    for stage in (Stage.LANDED, Stage.DONE):
        for event in (Event.RESTART, Event.LOST, Event.ARMED):
            with pytest.raises(IllegalTransition):
                advance(stage, event)


def test_a_whole_flight_with_a_loss_and_a_resume() -> None:
    stage = Stage.PRESTREAM
    seen = [stage]
    for event in (E.RESTART, E.ARMED, E.LOST, E.TELEMETRY_BACK, E.LOST, E.TELEMETRY_BACK, E.RESUMED, E.TOUCHDOWN,
                  E.DISARMED):  # fmt: skip
        stage = advance(stage, event)
        seen.append(stage)
    assert seen == [S.PRESTREAM, S.PRESTREAM, S.FLYING, S.LOST, S.RESUME, S.LOST, S.RESUME, S.FLYING, S.LANDED, S.DONE]


def test_what_a_stage_means_for_a_cycle() -> None:
    assert CONTROLLED == {Stage.FLYING, Stage.RESUME}  # LOST sends nothing; the rest send idle
    assert [s for s in Stage if simulator_armed(s)] == [Stage.FLYING]  # the bridge arms a simulator to fly only
