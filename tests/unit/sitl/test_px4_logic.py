"""Pure parts of the SITL's PX4 autopilot role: the commander (heartbeat, modes, the OFFBOARD handshake, arming and
disarming, failsafe choices and set-point gaps) and hostile input to the core."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.px4 import modes as pm
from tests.harness.failsafe_core import failsafe_core
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

SIH = ROOT / "configs" / "sih_quadx.toml"


# -- modes --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("mode", "armed", "base", "custom"),
    [
        (pm.AUTO_LOITER, False, 29, 0x03040000),
        (pm.POSCTL, False, 81, 0x00030000),
        (pm.OFFBOARD, False, 1, 0x00060000),
        (pm.OFFBOARD, True, 129, 0x00060000),
        (pm.AUTO_RTL, True, 157, 0x05040000),
        (pm.AUTO_LAND, False, 29, 0x06040000),
    ],
)
def test_heartbeat_fields_match_px4_observed(mode: pm.Mode, armed: bool, base: int, custom: int) -> None:
    assert pm.base_mode(mode, armed) == base
    assert pm.custom_mode(mode) == custom
    assert pm.mode_from_custom(custom) == mode


def test_mode_names_agree_with_pymavlink() -> None:
    from tiltlink.wire.mavlink import mavutil

    for mode, name in [(pm.OFFBOARD, "OFFBOARD"), (pm.AUTO_LOITER, "LOITER"), (pm.AUTO_RTL, "RTL"),
                       (pm.AUTO_LAND, "LAND"), (pm.POSCTL, "POSCTL")]:  # fmt: skip
        assert mavutil.interpret_px4_mode(pm.base_mode(mode, False), pm.custom_mode(mode)) == name


def _streaming(c: pm.Commander, t0: float, t1: float, hz: float = 50.0) -> None:
    t = t0
    while t <= t1:
        c.setpoint(t)
        c.update(t, landed=True)
        t += 1.0 / hz


def test_commander_offboard_handshake_as_observed() -> None:
    c = pm.Commander()
    assert c.heartbeat(0.0) == (29, 0x03040000, 3)
    # OFFBOARD while disarmed without setpoints: accepted, but not ready (status 0) and arming refused
    assert c.set_mode(pm.OFFBOARD, 0.0) == pm.ACCEPTED
    assert c.heartbeat(0.0) == (1, 0x00060000, 0)
    assert c.arm(0.1, landed=True) == pm.TEMPORARILY_REJECTED
    assert any("Arming denied" in text for _, text in c.texts)
    # setpoints streaming for 1.2 s: ready, arming accepted, armed OFFBOARD 129 / active
    _streaming(c, 1.0, 2.2)
    assert c.heartbeat(2.2) == (1, 0x00060000, 3)
    assert c.arm(2.2, landed=True) == pm.ACCEPTED
    assert c.heartbeat(2.2) == (129, 0x00060000, 4)
    # fly; then setpoints stop at 3.0: at 3.0 + COM_OF_LOSS_T + 1 s nothing yet, just after: RTL, critical
    c.setpoint(3.0)
    c.update(3.0, landed=False)
    c.update(5.0, landed=False)
    assert c.mode == pm.OFFBOARD
    c.update(5.01, landed=False)
    assert c.heartbeat(5.01) == (157, 0x05040000, 5)
    assert any("Failsafe" in text for _, text in c.texts)
    # the RTL lands: 2 s after touchdown the commander disarms, back to rest
    c.update(10.0, landed=True)
    assert c.armed
    c.update(12.0, landed=True)
    assert not c.armed
    assert c.heartbeat(12.0) == (29, 0x03040000, 3)


def test_offboard_rejected_while_armed_without_stream() -> None:
    c = pm.Commander()
    assert c.arm(0.0, landed=True) == pm.ACCEPTED  # in AUTO.LOITER
    assert c.set_mode(pm.OFFBOARD, 0.5) == pm.TEMPORARILY_REJECTED
    assert c.mode == pm.AUTO_LOITER
    c.setpoint(0.6)
    assert c.set_mode(pm.OFFBOARD, 0.7) == pm.ACCEPTED


def test_unsupported_mode_is_rejected() -> None:
    c = pm.Commander()
    assert c.set_mode(pm.Mode(pm.MAIN_MANUAL), 0.0) == pm.TEMPORARILY_REJECTED
    assert c.mode == pm.AUTO_LOITER


def test_auto_disarm_after_10_s_landed_and_not_before() -> None:
    c = pm.Commander()
    c.arm(0.0, landed=True)
    c.update(9.9, landed=True)
    assert c.armed
    c.update(10.0, landed=True)
    assert not c.armed
    assert any("auto preflight" in text for _, text in c.texts)


def test_disarm_denied_in_air_unless_forced() -> None:
    c = pm.Commander()
    c.arm(0.0, landed=True)
    c.update(1.0, landed=False)
    assert c.disarm(1.0, landed=False) == pm.TEMPORARILY_REJECTED
    assert c.armed
    assert c.disarm(1.0, landed=False, forced=True) == pm.ACCEPTED
    assert not c.armed


@pytest.mark.parametrize(
    ("action", "mode", "armed"),
    [
        (pm.FailsafeAction.HOLD, pm.AUTO_LOITER, True),
        (pm.FailsafeAction.LAND, pm.AUTO_LAND, True),
        (pm.FailsafeAction.DISARM, pm.AUTO_LOITER, False),
        (pm.FailsafeAction.RTL, pm.AUTO_RTL, True),
    ],
)
def test_failsafe_actions_and_custom_timeout(action: pm.FailsafeAction, mode: pm.Mode, armed: bool) -> None:
    c = pm.Commander(pm.CommanderParams(offboard_loss_timeout=0.3, failsafe=action))
    c.setpoint(0.0)
    c.set_mode(pm.OFFBOARD, 0.0)
    c.arm(0.0, landed=True)
    c.update(0.1, landed=False)
    c.update(0.31, landed=False)  # past COM_OF_LOSS_T: no longer available, but no switch yet (as PX4)
    assert c.mode == pm.OFFBOARD and not c.offboard_alive(0.31) and not c.failsafe_active
    c.update(1.29, landed=False)
    assert c.mode == pm.OFFBOARD
    c.update(1.31, landed=False)  # COM_OF_LOSS_T + the observed 1 s switch delay
    assert c.mode == mode
    assert c.armed is armed
    if armed:
        assert c.heartbeat(1.31)[2] == pm.STATE_CRITICAL


def _armed_offboard(now: float = 0.0) -> pm.Commander:
    c = pm.Commander()  # COM_OF_LOSS_T 1.0, as in px4-observed.md
    c.setpoint(now)
    c.set_mode(pm.OFFBOARD, now)
    c.arm(now, landed=True)
    c.update(now + 0.01, landed=False)
    c.texts.clear()
    return c


@pytest.mark.parametrize("gap", [1.5, 1.9])
def test_a_setpoint_gap_under_2_s_leaves_no_trace(gap: float) -> None:
    """PX4 tolerated gaps of 1.5 s and 1.9 s: no heartbeat change, no failsafe, no STATUSTEXT, nothing latched."""
    c = _armed_offboard()
    before = c.heartbeat(0.0)
    t = 0.0
    while t < gap:
        t = round(t + 0.004, 6)
        c.update(t, landed=False)
        assert c.heartbeat(t) == before
    c.setpoint(gap)
    for k in range(1, 1000):  # then setpoints again at 250 Hz for 4 s
        t = gap + k * 0.004
        c.setpoint(t)
        c.update(t, landed=False)
    assert c.mode == pm.OFFBOARD and c.armed and not c.failsafe_active
    assert c.heartbeat(t) == before == (129, 0x00060000, pm.STATE_ACTIVE)
    assert c.texts == []


def test_a_stop_switches_once_2_s_after_the_last_setpoint() -> None:
    c = _armed_offboard()
    switched = []
    for k in range(1, 1000):
        t = k * 0.004
        c.update(t, landed=False)
        if c.mode != pm.OFFBOARD and not switched:
            switched.append(t)
    assert switched and switched[0] == pytest.approx(2.0, abs=0.005)
    assert c.heartbeat(4.0) == (157, 0x05040000, pm.STATE_CRITICAL)
    assert sum("Failsafe" in text for _, text in c.texts) == 1


_floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=32),
    st.sampled_from([0.0, 1.0, -1.0, 1e38, -1e38, 3.0e-39]),
)


@settings(max_examples=25, deadline=None)
@given(
    mask=st.integers(0, 255),
    q=st.lists(_floats, min_size=4, max_size=4),
    rates=st.lists(_floats, min_size=3, max_size=3),
    thrust=_floats,
    controls=st.lists(_floats, min_size=4, max_size=4),
    cmd=st.sampled_from([20, 21, 176, 400, 510, 511, 512, 520, 31999]),
    params=st.lists(_floats, min_size=4, max_size=4),
)
def test_hostile_fields_never_crash_nor_make_a_nan_state(
    mask: int, q: list[float], rates: list[float], thrust: float, controls: list[float], cmd: int, params: list[float]
) -> None:
    core, send = failsafe_core("rtl")
    core.profile = "px4-1.13"
    good = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, 0.6)
    send(good)
    send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
    send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(5):
        send(good)
        core.tick()
    send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *params, 0, 0, 0))
    for _ in range(10):
        send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust))
        core.tick()
        send(mavlink.MAVLink_set_actuator_control_target_message(0, 0, 1, 1, [*controls, 0, 0, 0, 0]))
        core.tick()
    st_ = core.vehicle.state
    assert all(math.isfinite(x) for x in (*st_.p, *st_.v, *st_.q, *st_.w, *st_.u))
    assert all(math.isfinite(x) for x in core.rotor_thrust)
    assert not [k for k in core.counters if k.startswith("message that could not be handled")]
