"""The SITL autopilot's flight modes beyond OFFBOARD rates: takeoff, land, position offboard (PX4's position
controller and SET_POSITION_TARGET_LOCAL_NED), driven in-process through decoded MAVLink messages."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from sitl.autopilot.offboard_position import decode_local_ned
from sitl.px4 import modes as pm
from sitl.px4.control import dcm_z, yaw_of
from sitl.px4.position import MPC_PARAM_NAMES, MPCParams, PositionControl, TrajectorySetpoint, constrain_xy
from tests.harness.autopilot_client import MASK_POSITION, MASK_VELOCITY, NAN, CoreClient
from tiltlink.wire.mavlink import mavlink


def _msg(frame: int, mask: int, pos: tuple[float, ...] = (1, 2, -3), vel: tuple[float, ...] = (0.5, 0, 0),
         acc: tuple[float, ...] = (0, 0, 0), yaw: float = 0.3, yaw_rate: float = 0.1) -> Any:  # fmt: skip
    return mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *pos, *vel, *acc, yaw, yaw_rate)


LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


# -- SET_POSITION_TARGET_LOCAL_NED as PX4's receiver reads it -----------------------------------------------
def test_type_mask_selects_fields_as_px4() -> None:
    sp = decode_local_ned(_msg(1, MASK_POSITION), LEVEL)
    assert isinstance(sp, TrajectorySetpoint)
    assert np.allclose(sp.position, [1, 2, -3]) and np.isnan(sp.velocity).all() and np.isnan(sp.acceleration).all()
    assert sp.yaw == pytest.approx(0.3) and math.isnan(sp.yawspeed)
    sp = decode_local_ned(_msg(1, MASK_VELOCITY), LEVEL)
    assert isinstance(sp, TrajectorySetpoint)
    assert np.isnan(sp.position).all() and np.allclose(sp.velocity, [0.5, 0, 0])
    # only z ignored: x, y kept; yaw ignored, yaw rate used
    sp = decode_local_ned(_msg(1, 4 | 0b111111000 | 1024), LEVEL)
    assert isinstance(sp, TrajectorySetpoint)
    assert np.allclose(sp.position[:2], [1, 2]) and math.isnan(sp.position[2])
    assert math.isnan(sp.yaw) and sp.yawspeed == pytest.approx(0.1)
    # a NaN in a used field is "not set", as PX4 passes it on
    sp = decode_local_ned(_msg(1, MASK_POSITION, pos=(NAN, 2, -3)), LEVEL)
    assert isinstance(sp, TrajectorySetpoint) and math.isnan(sp.position[0]) and sp.position[1] == 2


def test_body_frame_rotates_velocity_by_the_attitude() -> None:
    facing_east = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    sp = decode_local_ned(_msg(8, MASK_VELOCITY, vel=(1, 0, -0.5)), facing_east)
    assert isinstance(sp, TrajectorySetpoint)
    assert np.allclose(sp.velocity, [0, 1, -0.5], atol=1e-9) and np.isnan(sp.position).all()


@pytest.mark.parametrize(
    ("frame", "mask", "reason"),
    [
        (7, MASK_POSITION, "coordinate frame 7 unsupported"),
        (9, MASK_VELOCITY, "coordinate frame 9 unsupported"),
        (1, 0b111111 | 512 | 3072, "force not supported"),
        (1, 0b111111111, "invalid"),
    ],
)
def test_refusals_name_the_reason(frame: int, mask: int, reason: str) -> None:
    out = decode_local_ned(_msg(frame, mask, acc=(1, 0, 0)), LEVEL)
    assert isinstance(out, str) and out == f"SET_POSITION_TARGET_LOCAL_NED {reason}"


# -- the position controller --------------------------------------------------------------------------------
def test_constrain_xy_keeps_the_position_part_first() -> None:
    assert np.allclose(constrain_xy(np.array([1.0, 0]), np.array([0, 1.0]), 5.0), [1, 1])
    assert np.allclose(constrain_xy(np.array([6.0, 0]), np.array([0, 3.0]), 5.0), [5, 0])
    v = constrain_xy(np.array([3.0, 0]), np.array([0, 10.0]), 5.0)
    assert np.linalg.norm(v) == pytest.approx(5.0) and v[0] == pytest.approx(3.0)


def _ctrl(**kw: float) -> PositionControl:
    return PositionControl(MPCParams(**kw), hover_thrust=0.49)


def test_hover_at_target_is_level_at_hover_thrust() -> None:
    c = _ctrl()
    q, thrust, _ = c.update(TrajectorySetpoint(np.array([0, 0, -2.0]), yaw=0.5), np.array([0, 0, -2.0]),
                            np.zeros(3), 0.5, 0.004)  # fmt: skip
    assert thrust == pytest.approx(0.49, abs=1e-6)
    assert np.allclose(dcm_z(q), [0, 0, 1], atol=1e-9) and yaw_of(q) == pytest.approx(0.5)


def test_limits_tilt_velocity_and_climb() -> None:
    c = _ctrl()
    q, _, _ = c.update(TrajectorySetpoint(np.array([100.0, 0, -2])), np.array([0, 0, -2.0]), np.zeros(3), 0, 0.004)
    assert math.degrees(math.acos(dcm_z(q)[2])) == pytest.approx(45.0, abs=0.01)  # MPC_TILTMAX_AIR
    assert np.linalg.norm(c.vel_sp[:2]) == pytest.approx(12.0)  # MPC_XY_VEL_MAX
    c.update(TrajectorySetpoint(np.array([0, 0, -100.0])), np.zeros(3), np.zeros(3), 0, 0.004)
    assert c.vel_sp[2] == pytest.approx(-3.0)  # MPC_Z_VEL_MAX_UP
    c.update(TrajectorySetpoint(np.array([0, 0, 100.0])), np.zeros(3), np.zeros(3), 0, 0.004)
    assert c.vel_sp[2] == pytest.approx(1.5)  # MPC_Z_VEL_MAX_DN
    c.update(TrajectorySetpoint(np.array([0, 0, -100.0])), np.zeros(3), np.zeros(3), 0, 0.004, speed_up=1.5)
    assert c.vel_sp[2] == pytest.approx(-1.5)  # takeoff's MPC_TKO_SPEED
    # acceleration feed-forward alone tilts the thrust towards it
    q, _, _ = c.update(TrajectorySetpoint(acceleration=np.array([2.0, 0, 0])), np.zeros(3), np.zeros(3), 0, 0.004)
    assert dcm_z(q)[0] < -0.1  # body z (down) leans back: thrust forward


def test_a_gain_written_by_name_acts_at_once() -> None:
    prm = MPCParams()
    c = PositionControl(prm, 0.49)
    sp = TrajectorySetpoint(np.array([1.0, 0, 0]))
    c.update(sp, np.zeros(3), np.zeros(3), 0, 0.004)
    assert c.vel_sp[0] == pytest.approx(0.95)
    prm.set("MPC_XY_P", 2.0)
    c.update(sp, np.zeros(3), np.zeros(3), 0, 0.004)
    assert c.vel_sp[0] == pytest.approx(2.0) and prm.get("MPC_XY_P") == 2.0
    assert MPCParams().get("MIS_TAKEOFF_ALT") == 2.5 and MPCParams().get("MPC_TKO_SPEED") == 1.5
    assert all(n.startswith(("MPC_", "MIS_", "NAV_")) for n in MPC_PARAM_NAMES)


def test_refused_position_targets_are_no_proof_of_life_and_say_why() -> None:
    veh = CoreClient()
    frame7 = _msg(7, MASK_POSITION)
    glob = mavlink.MAVLink_set_position_target_global_int_message(0, 1, 1, 6, MASK_POSITION, 0, 0, 10, 0, 0, 0,
                                                                  0, 0, 0, 0, 0)  # fmt: skip
    for _ in range(5):
        veh.send(frame7)
        veh.send(glob)
    assert veh.command(176, 1, 6, 0) == pm.ACCEPTED  # disarmed: recorded
    assert veh.command(400, 1) == pm.TEMPORARILY_REJECTED  # no proof of life
    texts = veh.texts()
    frame7 = "SET_POSITION_TARGET_LOCAL_NED coordinate frame 7 unsupported"
    assert sum(frame7.startswith(t) for t in texts) == 1  # once, not once per message
    assert any(t.startswith("SET_POSITION_TARGET_GLOBAL_INT is not supported"[:40]) for t in texts)
    assert veh.core.counters["SET_POSITION_TARGET_LOCAL_NED coordinate frame 7 unsupported"] == 5
