"""End to end: ``python -m sitl autopilot --lockstep`` against a raw pymavlink client over UDP.

Each test starts its own autopilot on a free port (``--port 0``), points it at the client's socket, and stops
it by PID in teardown. Lockstep: the simulated clock moves 4 ms per setpoint, so nothing here depends on the
machine's speed; the client keeps in step by waiting for the ATTITUDE stamp of the period it just paid for.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.harness.autopilot_process import HOVER, AutopilotProcess, arm_offboard, last_of

pytestmark = pytest.mark.e2e  # every test starts `python -m sitl autopilot`


@pytest.fixture
def ap() -> Iterator[AutopilotProcess]:
    a = AutopilotProcess()
    try:
        yield a
    finally:
        a.stop()


def test_at_rest_heartbeat_and_streams(ap: AutopilotProcess) -> None:
    hb = ap.wait_for(lambda m: m.get_type() == "HEARTBEAT")
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status) == (2, 12, 29, 0x03040000, 3)
    assert hb.mavlink_version == 3
    msgs = ap.fly(0.2, ap.nan_setpoint)
    ext = last_of(msgs, "EXTENDED_SYS_STATE")
    assert ext.landed_state == 1
    imu = last_of(msgs, "HIGHRES_IMU")
    assert imu.fields_updated == 63 and imu.zacc == pytest.approx(-9.81, abs=0.05)
    odo = last_of(msgs, "ODOMETRY")
    assert (odo.frame_id, odo.child_frame_id) == (1, 1)
    aq = last_of(msgs, "ATTITUDE_QUATERNION")
    assert list(aq.repr_offset_q) == [0, 0, 0, 0] and aq.q1 == pytest.approx(1.0)


def test_full_offboard_handshake_loss_failsafe_disarm(ap: AutopilotProcess) -> None:
    # OFFBOARD without setpoints while disarmed: accepted, but not ready; arming refused with a reason
    assert ap.command(176, 1, 6, 0) == 0
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (1, 0x00060000, 0)
    assert ap.command(400, 1) == 1
    text = ap.wait_for(lambda m: m.get_type() == "STATUSTEXT")
    assert "Arming denied" in text.text
    # stream body-rate setpoints for 1.2 s, then OFFBOARD and arm
    ap.fly(1.2, ap.rates)
    assert ap.command(176, 1, 6, 0) == 0
    assert ap.command(400, 1) == 0
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (129, 0x00060000, 4)
    # fly: climb, then hover
    ap.fly(0.8, lambda: ap.rates(thrust=HOVER * 1.3))
    msgs = ap.fly(0.5, ap.rates)
    pos = last_of(msgs, "LOCAL_POSITION_NED")
    assert pos.z < -0.3  # NED: up is negative z
    assert last_of(msgs, "EXTENDED_SYS_STATE").landed_state == 2
    # setpoint loss: keep the lockstep clock going with setpoints that are no proof of life (NaN)
    ap.inbox.clear()
    msgs = ap.fly(2.3, ap.nan_setpoint)  # PX4 switches ~2 s after the last setpoint (COM_OF_LOSS_T 1 s + 1 s)
    assert any(m.get_type() == "STATUSTEXT" and "Failsafe" in m.text for m in msgs + ap.inbox)
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (157, 0x05040000, 5)
    # RTL: already above the launch point, so it lands and disarms 2 s after touchdown
    landed_and_disarmed = False
    for _ in range(12):
        msgs = ap.fly(1.0, ap.nan_setpoint)
        hbs = [m for m in msgs if m.get_type() == "HEARTBEAT"]
        if hbs and not hbs[-1].base_mode & 128:
            landed_and_disarmed = True
            break
    assert landed_and_disarmed
    assert last_of(msgs, "EXTENDED_SYS_STATE").landed_state == 1
    assert abs(last_of(msgs, "LOCAL_POSITION_NED").z) < 0.01


def test_command_acks_as_px4(ap: AutopilotProcess) -> None:
    assert ap.command(31999) == 3  # unknown: UNSUPPORTED
    assert ap.command(511, 9999, 1000) == 4  # SET_MESSAGE_INTERVAL, unknown id: FAILED
    assert ap.command(511, 31, 1000) == 0  # ATTITUDE_QUATERNION at 1 kHz: ACCEPTED
    assert ap.command(176, 1, 3, 0) == 0  # POSCTL
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode) == (81, 0x00030000)
    assert ap.command(176, 1, 4, 3) == 0  # AUTO.LOITER
    hb = ap.heartbeat_now()
    assert (hb.base_mode, hb.custom_mode, hb.system_status) == (29, 0x03040000, 3)
    assert ap.command(176, 1, 1, 0) == 1  # MANUAL: this SITL cannot fly it
    assert ap.command(512, 9999) == 4  # REQUEST_MESSAGE of something not streamed
    # arm addressed to system 77: no ACK, nothing happens
    ap.command(400, 1, target=77, wait=False)
    time.sleep(0.3)
    assert not [m for m in ap.poll(0.1) if m.get_type() == "COMMAND_ACK"]
    assert not ap.heartbeat_now().base_mode & 128
    # arm in AUTO.LOITER on the ground, then disarm
    assert ap.command(400, 1) == 0
    assert ap.heartbeat_now().base_mode == 29 + 128
    assert ap.command(400, 0) == 0
    assert ap.heartbeat_now().base_mode == 29


def test_offboard_rejected_without_stream_while_armed(ap: AutopilotProcess) -> None:
    assert ap.command(400, 1) == 0  # armed in AUTO.LOITER
    assert ap.command(176, 1, 6, 0) == 1  # no setpoints: TEMPORARILY_REJECTED
    assert ap.heartbeat_now().custom_mode == 0x03040000
    # setpoints that are NaN are no proof of life either
    ap.fly(0.2, ap.nan_setpoint)
    assert ap.command(176, 1, 6, 0) == 1
    ap.fly(0.2, ap.rates)
    assert ap.command(176, 1, 6, 0) == 0
    # the SET_MODE message maps to the same command
    assert ap.command(400, 0) == 0
    ap.enc.set_mode_send(1, 1, 0x03040000)
    ack = ap.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 176)
    assert ack.result == 0
    assert ap.heartbeat_now().custom_mode == 0x03040000


def _rate(msgs: list[Any], mtype: str, stamp: str = "time_boot_ms", scale: float = 1e-3) -> float:
    ts = [getattr(m, stamp) * scale for m in msgs if m.get_type() == mtype]
    if len(ts) < 2:
        return 0.0
    return (len(ts) - 1) / (ts[-1] - ts[0])


def test_message_intervals_measured_as_rates(ap: AutopilotProcess) -> None:
    msgs = ap.fly(2.0, ap.nan_setpoint)
    assert _rate(msgs, "ATTITUDE") == pytest.approx(100.0, rel=0.03)
    assert _rate(msgs, "ATTITUDE_QUATERNION") == pytest.approx(50.0, rel=0.03)
    assert _rate(msgs, "HIGHRES_IMU", "time_usec", 1e-6) == pytest.approx(50.0, rel=0.03)
    assert _rate(msgs, "LOCAL_POSITION_NED") == pytest.approx(30.0, rel=0.05)
    assert _rate(msgs, "ODOMETRY", "time_usec", 1e-6) == pytest.approx(30.0, rel=0.05)
    assert len([m for m in msgs if m.get_type() == "EXTENDED_SYS_STATE"]) in (10, 11)
    assert ap.command(511, 31, 1000) == 0  # ATTITUDE_QUATERNION 1 kHz (= the physics rate)
    assert ap.command(511, 32, -1) == 0  # LOCAL_POSITION_NED off
    assert ap.command(511, 105, 100) == 0  # HIGHRES_IMU at 10 kHz: clamped to the physics rate
    msgs = ap.fly(1.0, ap.nan_setpoint)
    assert _rate(msgs, "ATTITUDE_QUATERNION") == pytest.approx(1000.0, rel=0.03)
    assert _rate(msgs, "HIGHRES_IMU", "time_usec", 1e-6) == pytest.approx(1000.0, rel=0.03)
    assert not [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    assert ap.command(510, 105) == 0  # GET_MESSAGE_INTERVAL
    mi = ap.wait_for(lambda m: m.get_type() == "MESSAGE_INTERVAL" and m.message_id == 105)
    assert mi.interval_us == 1000
    assert ap.command(512, 244, 32) == 0  # REQUEST_MESSAGE(MESSAGE_INTERVAL, LOCAL_POSITION_NED)
    mi = ap.wait_for(lambda m: m.get_type() == "MESSAGE_INTERVAL" and m.message_id == 32)
    assert mi.interval_us == -1
    assert ap.command(511, 31, 0) == 0  # back to the default
    msgs = ap.fly(1.0, ap.nan_setpoint)
    assert _rate(msgs, "ATTITUDE_QUATERNION") == pytest.approx(50.0, rel=0.05)


def test_px4_1_14_ignores_actuator_control_target(ap: AutopilotProcess) -> None:
    ap.fly(0.5, lambda: ap.actuators([0, 0, 0, 0.7]))
    assert ap.command(176, 1, 6, 0) == 0  # disarmed: selectable ...
    assert ap.command(400, 1) == 1  # ... but 139 was no proof of life
    assert ap.heartbeat_now().system_status == 0


def test_px4_1_13_accepts_actuator_control_target() -> None:
    ap = AutopilotProcess("--profile", "px4-1.13")
    try:
        arm_offboard(ap, lambda: ap.actuators([0, 0, 0, 0.7]))
        msgs = ap.fly(1.0, lambda: ap.actuators([0, 0, 0, 0.7]))
        assert last_of(msgs, "LOCAL_POSITION_NED").z < -0.5
        # a pure roll command rolls right (FRD +x)
        msgs = ap.fly(0.2, lambda: ap.actuators([0.05, 0, 0, 0.6]))
        assert last_of(msgs, "ATTITUDE").rollspeed > 0.3
    finally:
        ap.stop()


def test_hover_held_by_body_rate_setpoints(ap: AutopilotProcess) -> None:
    """Zero body rates and a thrust from a client-side altitude PD on LOCAL_POSITION_NED hold a hover."""
    arm_offboard(ap, ap.rates)
    z_sp = -2.0

    def hold() -> None:
        z, vz = ap.last_pos.z, ap.last_pos.vz
        ap.rates(thrust=min(max(HOVER * (1.0 + 0.4 * (z - z_sp) + 0.25 * vz), 0.0), 1.0))

    msgs = ap.fly(5.0, hold)
    pos = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    last_second = pos[-30:]
    assert all(abs(m.z - z_sp) < 0.05 for m in last_second)
    assert all(abs(m.x) < 0.01 and abs(m.y) < 0.01 for m in pos)
    att = [m for m in msgs if m.get_type() == "ATTITUDE"]
    assert max(abs(m.roll) + abs(m.pitch) for m in att) < 0.01
    # a yaw-rate setpoint is tracked by the rate loop, without losing the hover
    msgs = ap.fly(1.5, lambda: ap.enc.set_attitude_target_send(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0.5, HOVER))
    assert last_of(msgs, "ATTITUDE").yawspeed == pytest.approx(0.5, abs=0.05)
    assert last_of(msgs, "LOCAL_POSITION_NED").z < -1.5


def test_attitude_setpoint_branch(ap: AutopilotProcess) -> None:
    arm_offboard(ap, ap.rates)
    ap.fly(1.0, lambda: ap.rates(thrust=HOVER * 1.3))
    roll = math.radians(10.0)
    q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
    msgs = ap.fly(1.5, lambda: ap.attitude(q, thrust=HOVER / math.cos(roll)))
    att = last_of(msgs, "ATTITUDE")
    assert att.roll == pytest.approx(roll, abs=math.radians(1.0))
    assert abs(att.pitch) < math.radians(1.0)
    assert last_of(msgs, "LOCAL_POSITION_NED").vy > 0.3  # rolled right: drifts east (NED +y)
