"""The SITL autopilot's flight modes beyond OFFBOARD rates: takeoff, land, position offboard (PX4's position
controller and SET_POSITION_TARGET_LOCAL_NED), driven in-process through decoded MAVLink messages."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sitl.autopilot import AutopilotCore, load_vehicle_with_autopilot
from sitl.autopilot.common import quat_ned, vec_ned
from sitl.autopilot.offboard_position import decode_local_ned
from sitl.px4 import modes as pm
from sitl.px4.control import dcm_z, yaw_of
from sitl.px4.position import MPC_PARAM_NAMES, MPCParams, PositionControl, TrajectorySetpoint, constrain_xy
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

SIH = ROOT / "configs" / "sih_quadx.toml"
NAN = math.nan
# MAVSDK's type masks (offboard_impl.cpp): position + yaw, velocity + yaw
MASK_POSITION = 0x09F8
MASK_VELOCITY = 0x09C7


class _Capture:
    """The autopilot's output, decoded."""

    def __init__(self) -> None:
        self.parser = mavlink.MAVLink(None)
        self.msgs: list[Any] = []

    def write(self, buf: bytes) -> None:
        self.msgs.extend(self.parser.parse_buffer(buf) or [])

    def of(self, mtype: str) -> list[Any]:
        return [m for m in self.msgs if m.get_type() == mtype]


class Vehicle:
    """An AutopilotCore with a client that sends decoded messages to it."""

    def __init__(self, config: Path = SIH) -> None:
        params, ap = load_vehicle_with_autopilot(config)
        self.out = _Capture()
        self.core = AutopilotCore(params, mavlink.MAVLink(self.out, 1, 1), "px4-1.14", ap)
        self.enc, self.dec = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None)

    def send(self, msg: Any) -> bool:
        return self.core.handle(self.dec.parse_buffer(msg.pack(self.enc))[0])

    def command(self, cmd: int, *p: float) -> int:
        """COMMAND_LONG with params p (NaN-padded to 7); returns the ACK's result."""
        params = [*p, *[NAN] * (7 - len(p))]
        self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *params))
        acks = [a for a in self.out.of("COMMAND_ACK") if a.command == cmd]
        return int(acks[-1].result)

    def position_target(self, x: float, y: float, z: float, yaw: float, mask: int = MASK_POSITION) -> bool:
        return self.send(
            mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, mask, x, y, z, 0, 0, 0, 0, 0, 0, yaw, 0)
        )

    def velocity_target(self, vx: float, vy: float, vz: float, yaw: float) -> bool:
        return self.send(
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 1, MASK_VELOCITY, 0, 0, 0, vx, vy, vz, 0, 0, 0, yaw, 0
            )
        )

    def fly(self, seconds: float, each: Any = None, every: float = 0.05) -> None:
        for _ in range(round(seconds / every)):
            if each is not None:
                each()
            self.core.advance(every)

    @property
    def p(self) -> np.ndarray:
        return vec_ned(self.core.vehicle.state.p)

    @property
    def v(self) -> np.ndarray:
        return vec_ned(self.core.vehicle.state.v)

    @property
    def yaw(self) -> float:
        return yaw_of(quat_ned(self.core.vehicle.state.q))

    def texts(self) -> list[str]:
        return [
            bytes(m.text.encode() if isinstance(m.text, str) else m.text).decode() for m in self.out.of("STATUSTEXT")
        ]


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


# -- takeoff and land ---------------------------------------------------------------------------------------
@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_takeoff_disarmed_accepted_then_climbs_at_takeoff_speed_to_loiter() -> None:
    veh = Vehicle()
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
    veh.fly(6.0)
    assert -veh.p[2] == pytest.approx(2.5, abs=0.1) and np.linalg.norm(veh.v) < 0.1  # MIS_TAKEOFF_ALT held
    assert veh.core.landed_state() == 2
    assert any("default takeoff altitude: 2.5" in t for t in veh.texts())


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_takeoff_altitude_from_param7_amsl_and_never_down() -> None:
    veh = Vehicle()
    home = veh.core.params.sim.home_alt_m
    veh.command(400, 1)
    assert veh.command(22, NAN, NAN, NAN, NAN, NAN, NAN, home + 4.0) == pm.ACCEPTED
    veh.fly(10.0)
    assert -veh.p[2] == pytest.approx(4.0, abs=0.15) and veh.core.commander.mode == pm.AUTO_LOITER
    assert veh.command(22, NAN, NAN, NAN, NAN, NAN, NAN, home + 1.0) == pm.ACCEPTED
    veh.fly(3.0)
    assert -veh.p[2] == pytest.approx(4.0, abs=0.15)  # not lower
    assert "Already higher than takeoff altitude" in veh.texts()


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_land_after_takeoff_touches_down_and_disarms() -> None:
    veh = Vehicle()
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
def _offboard(veh: Vehicle, each: Any) -> None:
    each()
    assert veh.command(176, 1, 6, 0) == pm.ACCEPTED
    assert veh.command(400, 1) == pm.ACCEPTED


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_position_offboard_flies_to_the_target_and_heading() -> None:
    veh = Vehicle()
    assert veh.position_target(0, 0, 0, 0) is True  # a lockstep tick
    _offboard(veh, lambda: veh.position_target(0, 0, 0, 0))
    veh.fly(8.0, lambda: veh.position_target(5, -2, -5, math.pi / 2))
    assert np.allclose(veh.p, [5, -2, -5], atol=0.3) and np.linalg.norm(veh.v) < 0.2
    assert veh.yaw == pytest.approx(math.pi / 2, abs=0.05)
    assert veh.core.commander.mode == pm.OFFBOARD


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_velocity_offboard_tracks_velocity() -> None:
    veh = Vehicle()
    _offboard(veh, lambda: veh.velocity_target(0, 0, 0, 0))
    veh.fly(2.0, lambda: veh.velocity_target(0, 0, -2, 0))
    assert veh.v[2] == pytest.approx(-2.0, abs=0.15)
    veh.fly(4.0, lambda: veh.velocity_target(2, 0, 0, math.pi / 2))
    # SIH's drag (1 N per m/s on 1 kg) against MPC_XY_VEL_P 1.8 / I 0.4: PX4's gains lag by a few tenths here
    assert veh.v[0] == pytest.approx(2.0, abs=0.5) and np.allclose(veh.v[1:], 0, atol=0.1)
    assert veh.yaw == pytest.approx(math.pi / 2, abs=0.05)


def test_refused_position_targets_are_no_proof_of_life_and_say_why() -> None:
    veh = Vehicle()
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


@pytest.mark.e2e  # flies the closed loop for seconds (2-4 s each)
def test_param_set_of_a_position_gain_changes_the_flight_at_once() -> None:
    veh = Vehicle()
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
