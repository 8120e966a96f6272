"""The SITL's PX4 failsafes flown in process for seconds: HOLD brakes and holds altitude, RTL returns, lands and
disarms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.autopilot import AutopilotCore
from sitl.px4 import modes as pm
from tests.harness.failsafe_core import failsafe_core
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

SIH = ROOT / "configs" / "sih_quadx.toml"


def _fly_out_and_lose(failsafe: str) -> AutopilotCore:
    """Climb and drift sideways on attitude setpoints, then stop sending: returns the core."""

    core, send = failsafe_core(failsafe)
    h = core.hover_thrust
    rates = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, h * 1.3)
    send(rates)
    send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
    send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    for _ in range(300):
        send(rates)
        core.tick()
    a = math.radians(15.0)
    tilt = mavlink.MAVLink_set_attitude_target_message(
        0, 1, 1, 7, [math.cos(a / 2), math.sin(a / 2), 0, 0], 0, 0, 0, h / math.cos(a)
    )
    for _ in range(300):
        send(tilt)
        core.tick()
    assert core.vehicle.state.p[1] < -0.5  # drifted east (paper y is west)
    return core


@pytest.mark.e2e
def test_hold_failsafe_brakes_and_holds_altitude() -> None:
    core = _fly_out_and_lose("hold")
    core.advance(6.0)  # the switch at 2.0 s, then PX4's MPC gains settle in about 4 s
    assert core.commander.mode == pm.AUTO_LOITER and core.commander.armed
    p0 = core.vehicle.state.p
    core.advance(2.0)
    st = core.vehicle.state
    assert np.linalg.norm(st.p - p0) < 0.1 and np.linalg.norm(st.v) < 0.05
    assert st.p[2] > 2.0


@pytest.mark.e2e
def test_rtl_failsafe_returns_lands_and_disarms() -> None:
    core = _fly_out_and_lose("rtl")
    core.advance(2.1)  # the switch comes 2 s after the last setpoint (COM_OF_LOSS_T 1 s + 1 s, as PX4)
    assert core.commander.mode == pm.AUTO_RTL
    assert core.commander.heartbeat(core.t) == (157, 0x05040000, 5)
    for _ in range(30):
        core.advance(1.0)
        if not core.commander.armed:
            break
    assert not core.commander.armed
    st = core.vehicle.state
    assert core.vehicle.landed and np.linalg.norm(st.p[:2]) < 0.5
    assert all(math.isfinite(x) for x in (*st.p, *st.v, *st.q, *st.w))
