"""The SITL autopilot's flight modes flown in closed loop for seconds, in process through decoded MAVLink messages:
takeoff (altitude from param 7, never down), land and disarm, position and velocity offboard, a position gain
set by PARAM_SET acting at once."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sitl.px4 import modes as pm
from sitl.px4.position import TrajectorySetpoint
from tests.harness.autopilot_client import NAN, CoreClient
from tiltlink.wire.mavlink import mavlink


# -- takeoff and land ---------------------------------------------------------------------------------------
@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_takeoff_disarmed_accepted_then_climbs_at_takeoff_speed_to_loiter() -> None:
    veh = CoreClient()
    assert veh.command(22) == pm.ACCEPTED  # disarmed: accepted, as observed on PX4
    hb = veh.core.commander.heartbeat(veh.core.t)
    assert hb[:2] == (29, 0x02040000)  # AUTO.TAKEOFF
    assert veh.p[2] == 0.0  # nothing happens until armed
    assert veh.command(400, 1) == pm.ACCEPTED
    states, vz = set(), []
    for _ in range(120):
        veh.fly(0.05)
        states.add(veh.core.landed_state())
        vz.append(veh.v[2])
        if veh.core.commander.mode == pm.AUTO_LOITER:
            break
    assert veh.core.commander.mode == pm.AUTO_LOITER and 3 in states  # taking off, then Hold
    assert -min(vz) <= 1.5 + 0.1  # MPC_TKO_SPEED
    veh.fly(4.0)  # in process, so the same flight every run: within 7 cm and 7 cm/s 2.6 s after Hold
    assert -veh.p[2] == pytest.approx(2.5, abs=0.1) and np.linalg.norm(veh.v) < 0.1  # MIS_TAKEOFF_ALT held
    assert veh.core.landed_state() == 2
    assert any("default takeoff altitude: 2.5" in t for t in veh.texts())


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_takeoff_altitude_from_param7_amsl_and_never_down() -> None:
    veh = CoreClient()
    home = veh.core.params.sim.home_alt_m
    veh.command(400, 1)
    assert veh.command(22, NAN, NAN, NAN, NAN, NAN, NAN, home + 4.0) == pm.ACCEPTED
    veh.fly(8.0)  # within 10 cm and in Hold from 6.3 s on (in process: the same flight every run)
    assert -veh.p[2] == pytest.approx(4.0, abs=0.15) and veh.core.commander.mode == pm.AUTO_LOITER
    assert veh.command(22, NAN, NAN, NAN, NAN, NAN, NAN, home + 1.0) == pm.ACCEPTED
    veh.fly(3.0)
    assert -veh.p[2] == pytest.approx(4.0, abs=0.15)  # not lower
    assert "Already higher than takeoff altitude" in veh.texts()


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_land_after_takeoff_touches_down_and_disarms() -> None:
    veh = CoreClient()
    veh.command(22)
    veh.command(400, 1)
    veh.fly(8.0)
    assert veh.command(21) == pm.ACCEPTED
    veh.fly(1.0)
    assert veh.core.landed_state() == 4 and veh.v[2] == pytest.approx(0.7, abs=0.1)  # MPC_LAND_SPEED
    for _ in range(20):
        veh.fly(0.5)
        if not veh.core.commander.armed:
            break
    assert not veh.core.commander.armed and veh.core.commander.disarm_reason == "landing"
    assert veh.core.vehicle.landed and veh.core.landed_state() == 1


# -- position offboard --------------------------------------------------------------------------------------
def _offboard(veh: CoreClient, each: Any) -> None:
    each()
    assert veh.command(176, 1, 6, 0) == pm.ACCEPTED
    assert veh.command(400, 1) == pm.ACCEPTED


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_position_offboard_flies_to_the_target_and_heading() -> None:
    veh = CoreClient()
    assert veh.position_target(0, 0, 0, 0) is True  # a lockstep tick
    _offboard(veh, lambda: veh.position_target(0, 0, 0, 0))
    veh.fly(8.0, lambda: veh.position_target(5, -2, -5, math.pi / 2))
    assert np.allclose(veh.p, [5, -2, -5], atol=0.3) and np.linalg.norm(veh.v) < 0.2
    assert veh.yaw == pytest.approx(math.pi / 2, abs=0.05)
    assert veh.core.commander.mode == pm.OFFBOARD


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_velocity_offboard_tracks_velocity() -> None:
    veh = CoreClient()
    _offboard(veh, lambda: veh.velocity_target(0, 0, 0, 0))
    veh.fly(2.0, lambda: veh.velocity_target(0, 0, -2, 0))
    assert veh.v[2] == pytest.approx(-2.0, abs=0.15)
    veh.fly(4.0, lambda: veh.velocity_target(2, 0, 0, math.pi / 2))
    # SIH's drag (1 N per m/s on 1 kg) against MPC_XY_VEL_P 1.8 / I 0.4: PX4's gains lag by a few tenths here
    assert veh.v[0] == pytest.approx(2.0, abs=0.5) and np.allclose(veh.v[1:], 0, atol=0.1)
    assert veh.yaw == pytest.approx(math.pi / 2, abs=0.05)


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_param_set_of_a_position_gain_changes_the_flight_at_once() -> None:
    veh = CoreClient()
    table = veh.core.param_table
    assert all(name in table for name in ("MPC_XY_P", "MPC_TKO_SPEED", "MIS_TAKEOFF_ALT", "NAV_MC_ALT_RAD"))
    veh.send(mavlink.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 4.0, 9))
    veh.send(mavlink.MAVLink_param_set_message(1, 1, b"MPC_TKO_SPEED", 1.0, 9))
    assert veh.core.mpc.takeoff_alt == 4.0 and veh.core.mpc.tko_speed == 1.0
    veh.command(22)
    veh.command(400, 1)
    vz = []
    for _ in range(200):
        veh.fly(0.05)
        vz.append(veh.v[2])
    assert -min(vz) <= 1.0 + 0.1 and -veh.p[2] == pytest.approx(4.0, abs=0.15)
    veh.send(mavlink.MAVLink_param_set_message(1, 1, b"MPC_XY_P", 2.0, 9))
    c = veh.core.pos_ctrl
    c.update(TrajectorySetpoint(np.array([1.0, 0, 0])), np.zeros(3), np.zeros(3), 0.0, 0.004)
    assert c.vel_sp[0] == pytest.approx(2.0)
