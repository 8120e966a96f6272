"""The handshake state machine (tiltlink.px4.handshake) and its driver against a scripted lossy PX4: lost
commands, lost acknowledgements, TEMPORARILY_REJECTED then ACCEPTED, DENIED with PX4's reason, a late mode report,
never confirmed. Pure: the time is a number the test's ``tick`` advances, nothing sleeps."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import pytest

from tiltlink.link.errors import OffboardError
from tiltlink.link.handshake_driver import run_step
from tiltlink.link.uorb_commands import UorbCommandChannel, vehicle_command_fields
from tiltlink.px4.handshake import (
    ARM,
    DISARM,
    LAND,
    OFFBOARD,
    TIMING,
    CommandAck,
    Failed,
    Handshake,
    HandshakeTiming,
    MavResult,
    SendCommand,
    Step,
    Succeeded,
    VehicleReport,
    result_name,
)

DT = 0.01  # [s] of the test's clock per tick


@dataclass
class ScriptedPx4:
    """A PX4 behind a lossy link, as a CommandChannel. Commands take effect ``report_delay`` after they are
    accepted (the next mode report); ``results`` are answered in turn (then ACCEPTED)."""

    lose_commands: int = 0
    lose_acks: int = 0
    results: list[int] = field(default_factory=list)
    report_delay: float = 0.5
    never_reports: bool = False
    said: str = ""
    ready: bool | None = None
    landed: bool | None = None
    landed_at: float = math.inf
    streaming: bool = True
    armed: bool = False
    offboard: bool = False
    landing: bool = False
    now: float = 100.0
    peer: str = "system 1 on test:0"
    sent: list[tuple[float, int, tuple[float, ...], int]] = field(default_factory=list)
    setpoints: int = 0
    _acks: list[CommandAck] = field(default_factory=list)
    _effects: list[tuple[float, str, bool]] = field(default_factory=list)

    # -- CommandChannel
    def send_command(self, command: int, params: Sequence[float], attempt: int) -> None:
        self.sent.append((self.now, command, tuple(params), attempt))
        if self.lose_commands > 0:
            self.lose_commands -= 1
            return
        result = self.results.pop(0) if self.results else MavResult.ACCEPTED
        if result == MavResult.ACCEPTED and not self.never_reports:
            what = {176: "offboard", 400: "armed", 21: "landing"}[command]
            self._effects.append((self.now + self.report_delay, what, command != 400 or params[0] == 1.0))
        if self.lose_acks > 0:
            self.lose_acks -= 1
            return
        self._acks.append(CommandAck(command, int(result)))

    def receive_acks(self) -> Sequence[CommandAck]:
        out, self._acks = self._acks, []
        return out

    def report(self) -> VehicleReport:
        for t, what, value in list(self._effects):
            if t <= self.now:
                setattr(self, what, value)
                self._effects.remove((t, what, value))
        return VehicleReport(
            offboard=self.offboard,
            armed=self.armed,
            landing=self.landing,
            landed=True if self.now >= self.landed_at else self.landed,
            ready=self.ready,
            setpoints=self.setpoints,
            report_age=0.3,
            mode="nav_state 14 OFFBOARD" if self.offboard else "nav_state 4 AUTO_LOITER",
            said=self.said,
        )

    # -- the bridge's side
    def tick(self, timeout: float) -> None:
        self.now += DT
        if self.streaming:
            self.setpoints += 1

    def clock(self) -> float:
        return self.now


def run(px4: ScriptedPx4, step: Step, timing: HandshakeTiming = TIMING) -> bool:
    return run_step(px4, step, px4.tick, timing, clock=px4.clock)


def failure(px4: ScriptedPx4, step: Step, timing: HandshakeTiming = TIMING) -> OffboardError:
    with pytest.raises(OffboardError) as info:
        run(px4, step, timing)
    return info.value


def test_the_numbers_are_the_lossy_link_ones_for_every_wire() -> None:
    assert (TIMING.command_tries, TIMING.command_timeout, TIMING.confirm_timeout) == (8, 0.5, 5.0)
    assert OFFBOARD.command == 176 and OFFBOARD.params[:2] == (1.0, 6.0)
    assert (ARM.command, ARM.params, DISARM.params, LAND.command) == (400, (1.0,), (0.0,), 21)
    assert [result_name(r) for r in range(7)] == [
        "ACCEPTED", "TEMPORARILY_REJECTED", "DENIED", "UNSUPPORTED", "FAILED", "IN_PROGRESS", "CANCELLED",
    ]  # fmt: skip
    assert result_name(99) == "99"


def test_offboard_streams_first_then_asks_and_waits_for_the_mode_report() -> None:
    px4 = ScriptedPx4()
    assert run(px4, OFFBOARD) is True
    t_send = px4.sent[0][0]
    assert len(px4.sent) == 1 and px4.offboard
    assert t_send - 100.0 >= (TIMING.stream_setpoints - 1) * DT  # not before the stream ran
    assert px4.now - t_send >= px4.report_delay  # returned only once the report showed OFFBOARD


def test_no_stream_is_no_setpoint_set_and_nothing_is_sent() -> None:
    px4 = ScriptedPx4(streaming=False)
    err = failure(px4, OFFBOARD)
    assert err.result == "NO_SETPOINT_SET" and px4.sent == [] and "5 s" in str(err)


def test_lost_commands_are_tried_again_each_half_second_counting_the_tries() -> None:
    px4 = ScriptedPx4(lose_commands=3)
    run(px4, ARM)
    assert [s[3] for s in px4.sent] == [0, 1, 2, 3] and px4.armed
    gaps = [b[0] - a[0] for a, b in zip(px4.sent, px4.sent[1:], strict=False)]
    assert all(g == pytest.approx(0.5, abs=1.5 * DT) for g in gaps)


def test_lost_acks_with_the_report_showing_it_done_is_success_without_acknowledgement() -> None:
    px4 = ScriptedPx4(lose_acks=99)
    assert run(px4, ARM) is False
    assert px4.armed and 1 <= len(px4.sent) <= 2  # confirmed by the report while it still retried


def test_never_answered_is_a_timeout_naming_the_step_and_the_numbers() -> None:
    px4 = ScriptedPx4(lose_commands=99)
    err = failure(px4, ARM)
    assert err.result == "TIMEOUT" and len(px4.sent) == 8
    assert "arm" in str(err) and "8 tries of 0.5 s" in str(err) and "system 1 on test:0" in str(err)
    assert "reports do arrive" in str(err)  # the vehicle is heard: a lossy link, not a wrong system id
    assert px4.now - 100.0 == pytest.approx(8 * 0.5, abs=3 * DT)


def test_fewer_tries_come_from_the_timing_alone() -> None:
    px4 = ScriptedPx4(lose_commands=99)
    err = failure(px4, ARM, HandshakeTiming(command_tries=2, command_timeout=1.0))
    assert len(px4.sent) == 2 and "2 tries of 1 s" in str(err)


def test_disarm_retries_temporarily_rejected_until_accepted() -> None:
    px4 = ScriptedPx4(armed=True, landed=True, results=[MavResult.TEMPORARILY_REJECTED] * 2)
    run(px4, DISARM)
    assert not px4.armed and [s[2] for s in px4.sent] == [(0.0,)] * 3
    assert px4.sent[1][0] - px4.sent[0][0] >= TIMING.rejected_pause


def test_disarm_rejected_for_longer_than_the_land_window_is_denied_with_the_remedy() -> None:
    px4 = ScriptedPx4(armed=True, landed=True, results=[MavResult.TEMPORARILY_REJECTED] * 99)
    err = failure(px4, DISARM)
    assert err.result == "COMMAND_DENIED" and "TEMPORARILY_REJECTED" in str(err) and "COM_DISARM_LAND" in str(err)
    assert px4.sent[-1][0] - px4.sent[0][0] == pytest.approx(TIMING.landed_timeout, abs=TIMING.rejected_pause + DT)


def test_disarm_waits_for_the_land_detector_first() -> None:
    px4 = ScriptedPx4(armed=True, landed=False, landed_at=101.0)
    run(px4, DISARM)
    assert px4.sent[0][0] == pytest.approx(101.0, abs=DT)


def test_arm_refused_is_not_retried() -> None:
    px4 = ScriptedPx4(results=[MavResult.TEMPORARILY_REJECTED, MavResult.ACCEPTED])
    err = failure(px4, ARM)
    assert err.result == "COMMAND_DENIED" and "TEMPORARILY_REJECTED" in str(err) and len(px4.sent) == 1


def test_denied_carries_pxs_reason() -> None:
    px4 = ScriptedPx4(results=[MavResult.DENIED], said="Arming denied: Resolve system health failures first")
    err = failure(px4, ARM)
    assert err.result == "COMMAND_DENIED" and "(DENIED;" in str(err) and "Resolve system health" in str(err)


def test_arm_waits_for_pre_flight_checks_and_says_when_they_fail() -> None:
    px4 = ScriptedPx4(ready=False, results=[MavResult.DENIED])
    err = failure(px4, ARM)
    assert px4.sent[0][0] - 100.0 == pytest.approx(TIMING.ready_timeout, abs=DT)
    assert "pre-flight checks failing" in str(err)


def test_a_late_mode_report_within_the_confirmation_window_is_success() -> None:
    px4 = ScriptedPx4(report_delay=4.5)
    run(px4, OFFBOARD)
    assert px4.offboard and len(px4.sent) == 1  # accepted once: no repeated command while it waits


def test_accepted_but_never_reported_is_the_steps_own_error() -> None:
    err = failure(ScriptedPx4(never_reports=True), OFFBOARD)
    assert err.result == "MODE_NOT_ENTERED" and "OFFBOARD" in str(err) and "5 s" in str(err)
    assert "nav_state 4" in str(err)  # what the report showed instead
    err = failure(ScriptedPx4(never_reports=True), ARM)
    assert err.result == "NOT_ARMED"


def test_land_sends_nav_land_where_the_vehicle_is() -> None:
    px4 = ScriptedPx4()
    run(px4, LAND)
    assert px4.landing and px4.sent[0][1] == 21 and all(math.isnan(p) for p in px4.sent[0][2][3:])


def test_the_machine_ignores_in_progress_and_other_commands_acks() -> None:
    m = Handshake(ARM)
    report = VehicleReport(False, False, False, None, None, 0, 0.1)
    assert m.step(0.0, report) == (SendCommand(400, (1.0,), 0),)
    busy = (CommandAck(400, MavResult.IN_PROGRESS), CommandAck(176, MavResult.DENIED))
    assert m.step(0.1, report, busy) == ()
    assert m.step(0.2, report, (CommandAck(400, MavResult.ACCEPTED),)) == ()
    done = m.step(0.3, VehicleReport(False, True, False, None, None, 0, 0.1))
    assert done == (Succeeded("arm", True),) and m.step(0.4, report) == ()
    assert Handshake(ARM).outcome is None and not isinstance(m.outcome, Failed)


@dataclass
class Status:
    arming_state: int = 1
    nav_state: int = 4
    pre_flight_checks_pass: bool = True


@dataclass
class UorbState:
    status: Status = field(default_factory=Status)
    n_status: int = 0
    landed: bool | None = None
    acks: dict[int, int] = field(default_factory=dict)


def test_the_uorb_channel_reads_vehicle_status_and_acks_and_fills_vehicle_command() -> None:
    sent: list[tuple] = []
    state, now = UorbState(), [5.0]
    ch = UorbCommandChannel(sent.append, state, 1, "px4", lambda: 7, lambda: "m", clock=lambda: now[0])
    assert ch.report().ready is None and ch.report().report_age == math.inf
    state.n_status, state.status.nav_state, state.status.arming_state, state.landed = 1, 14, 2, False
    r = ch.report()
    assert (r.offboard, r.armed, r.landing, r.landed, r.ready, r.setpoints, r.report_age) == (
        True, True, False, False, True, 7, 0.0,
    )  # fmt: skip
    now[0] = 6.5
    assert ch.report().report_age == 1.5
    state.acks[400] = 1
    assert ch.receive_acks() == (CommandAck(400, 1),) and ch.receive_acks() == ()
    ch.send_command(176, (1.0, 6.0), 2)
    assert sent == [vehicle_command_fields(176, (1.0, 6.0), 1, 2)]
    assert sent[0] == (0, 1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0, 176, 1, 1, 255, 190, 2, True)
