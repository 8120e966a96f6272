"""Bridge handshake order and safety paths against a small fake PX4 on UDP (real time, timer-driven).

The fake answers commands like PX4 (ACK, heartbeat mode/armed), streams ATTITUDE_QUATERNION and
LOCAL_POSITION_NED of a vehicle resting at the origin, records every message the bridge sends, and can be told
to go stale, send NaN, send non-unit quaternions, stop its heartbeat, or be joined by a second system.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

from tests.harness.fake_px4_flight import FakePx4
from tests.harness.paths import ROOT
from tiltlink.bridge import (
    EXIT_HANDSHAKE,
    EXIT_NO_PEER,
    EXIT_PEER_LOST,
    EXIT_TELEMETRY,
    Bridge,
    BridgeError,
    BridgeOptions,
)
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.link.factory import make_link
from tiltlink.wire.mavlink import mavlink, new_parser

pytestmark = pytest.mark.e2e  # the real bridge loop, in real time, against a fake PX4 over UDP (about 1 s each)

CONFIG = load_config(ROOT / "configs" / "hummingbird.toml")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _bridge(port: int, say: Callable[[str], None] = lambda s: None, **kw: Any) -> Bridge:
    opts = BridgeOptions(
        output="rates",
        connect=f"udpin:127.0.0.1:{port}",
        rate=100.0,
        lockstep=kw.pop("lockstep", False),
        heartbeat_timeout=kw.pop("heartbeat_timeout", 3.0),
        prestream=0.2,
        vehicle_check=kw.pop("vehicle_check", False),  # the fake speaks no parameter protocol (--skip-vehicle-check)
        **kw,
    )
    mission = Mission(make_scenario("hover", duration=0.5), takeoff=0.3, settle=0.1, land=0.3)
    return Bridge(opts, lambda: make_link(opts, CONFIG.geometry), Controller(CONFIG), mission, say=say)


@pytest.fixture
def fake() -> Any:
    made: list[FakePx4] = []

    def make(**kw: Any) -> tuple[FakePx4, int]:
        port = _free_port()
        f = FakePx4(port, **kw)
        made.append(f)
        return f, port

    yield make
    for f in made:
        f.close()


def test_handshake_order_and_clean_landing(fake: Any) -> None:
    px4, port = fake()
    stats = _bridge(port).run()
    deadline = time.monotonic() + 2.0  # the restores at close are sent, not waited for: let them arrive
    while time.monotonic() < deadline and sum(n == "COMMAND_LONG" and m.param2 == 0 and m.command == 511
                                              for _, n, m in list(px4.received)) < 6:  # fmt: skip
        time.sleep(0.01)
    names = px4.names()
    cmds = [(i, m.command, m.param1) for i, (_, n, m) in enumerate(px4.received) if n == "COMMAND_LONG"]
    longs = {i: m for i, (_, n, m) in enumerate(px4.received) if n == "COMMAND_LONG"}
    # the stream plan (interval > 0 or -1 off) comes before the handshake; the restores (0: PX4's default) at close
    intervals = [i for i, m in longs.items() if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and m.param2]
    restored = [i for i, m in longs.items() if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and not m.param2]
    (mode_i,) = [i for i, c, _ in cmds if c == mavlink.MAV_CMD_DO_SET_MODE]
    arm_i = [i for i, c, p in cmds if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and p == 1.0]
    disarm_i = [i for i, c, p in cmds if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and p == 0.0]
    assert "HEARTBEAT" in names  # the bridge introduces itself (and keeps doing so at 1 Hz)
    assert intervals and max(intervals) < mode_i  # streams requested before the handshake
    assert names[:mode_i].count("SET_ATTITUDE_TARGET") >= 20  # 0.2 s at 100 Hz streamed before OFFBOARD
    assert arm_i and mode_i < arm_i[0]  # OFFBOARD, then arm
    assert disarm_i and disarm_i[0] > arm_i[0] and names[arm_i[0] : disarm_i[0]].count("SET_ATTITUDE_TARGET") > 50
    assert not px4.armed and stats.control_cycles > 50
    for _, m in px4.setpoints():
        vals = (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust)
        assert all(math.isfinite(v) for v in vals) and 0.0 <= m.thrust <= 1.0
    plan = {int(longs[i].param1): longs[i].param2 for i in intervals}
    assert plan[mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION] == pytest.approx(1e6 / 100.0)
    assert plan[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == pytest.approx(1e6 / 100.0)
    off = {mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, mavlink.MAVLINK_MSG_ID_ODOMETRY}
    assert all(plan[k] == -1.0 for k in off)  # streams the bridge does not read: off
    assert restored and min(restored) > disarm_i[0] and {int(longs[i].param1) for i in restored} == set(plan)


def _fly_then(px4: FakePx4, bridge: Bridge, action: Any, after: float = 0.3) -> BridgeError:
    def trigger() -> None:
        while bridge.stage != "flying":
            time.sleep(0.005)
        time.sleep(after)
        action(px4)

    threading.Thread(target=trigger, daemon=True).start()
    with pytest.raises(BridgeError) as info:
        bridge.run()
    return info.value


def _held_then_stopped(px4: FakePx4, t_fault: float, err: BridgeError, grace: float) -> None:
    """In rates output the hold is a level attitude (SET_ATTITUDE_TARGET type_mask 7: attitude and thrust, body
    rates ignored), the same every cycle of the grace, and nothing else follows it."""
    after = [(t, m) for t, m in px4.setpoints() if t > t_fault]
    first = next((i for i, (_, m) in enumerate(after) if m.type_mask == 7), None)
    assert first is not None, "a hold was sent"
    held = after[first:]
    assert all(m.type_mask == 7 for _, m in held), "no new control after the hold began"
    values = {(*m.q, m.thrust) for _, m in held}
    assert len(values) == 1, "during the grace period the hold is the same set point"
    qw, qx, qy, qz, thrust = next(iter(values))
    assert all(math.isfinite(v) for v in (qw, qx, qy, qz, thrust)) and 0.0 < thrust <= 1.0
    assert abs(qx) < 1e-6 and abs(qy) < 1e-6 and abs(qw * qw + qz * qz - 1.0) < 1e-6  # level, at some heading
    assert after[-1][0] - t_fault < grace + 0.25  # then the stream stops
    assert err.code == EXIT_TELEMETRY and "stopped streaming" in str(err) and "failsafe" in str(err)


def test_stale_telemetry_holds_then_stops_streaming(fake: Any) -> None:
    """End to end through the real MAVLink link; the gate's rules themselves (NaN, non-unit, grace, recovery)
    are unit-tested without sockets or sleeps in
    tests/unit/bridge/test_safety_gate.py and tests/unit/bridge/test_loop_fake_link.py."""
    px4, port = fake()
    bridge = _bridge(port, grace=0.2)
    t_fault: list[float] = []

    def go_stale(p: FakePx4) -> None:
        t_fault.append(time.monotonic())
        p.telemetry_on = False

    err = _fly_then(px4, bridge, go_stale)
    assert "stale" in str(err)
    _held_then_stopped(px4, t_fault[0], err, 0.2)


def test_peer_loss_is_reported(fake: Any) -> None:
    px4, port = fake()
    bridge = _bridge(port, peer_timeout=0.5, grace=2.0)  # silence, not stale telemetry, is what ends it here

    def go_silent(p: FakePx4) -> None:
        p.heartbeat_on = False
        p.telemetry_on = False

    err = _fly_then(px4, bridge, go_silent, after=0.1)
    assert err.code == EXIT_PEER_LOST and "no heartbeat" in str(err) and f"127.0.0.1:{port}" in str(err)


def test_lost_heartbeats_are_harmless_while_the_vehicle_streams_telemetry(fake: Any) -> None:
    """Every valid frame of the locked vehicle is proof of life (heartbeats come at 1 Hz, the timeout is 1.5 s)."""
    px4, port = fake()
    bridge = _bridge(port, peer_timeout=0.3)
    threading.Thread(target=lambda: (_wait_flying(bridge), setattr(px4, "heartbeat_on", False)), daemon=True).start()
    stats = bridge.run()  # the whole mission without a single heartbeat after arming
    assert stats.control_cycles > 50 and not px4.armed


def test_a_spoofed_disarmed_heartbeat_from_another_port_does_not_end_the_flight(fake: Any) -> None:
    """Another process sending system-1 heartbeats to the bridge's port (as a second autopilot on the machine did
    against a real PX4) is a system id conflict: warned, counted, never the peer."""
    _px4, port = fake()
    said: list[str] = []
    bridge = _bridge(port, say=said.append)
    spoof = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    enc = new_parser(1, 1)

    def spoofing() -> None:
        _wait_flying(bridge)
        for _ in range(20):
            buf = mavlink.MAVLink_heartbeat_message(2, 12, 1, 0x03040000, 3, 3).pack(enc)
            spoof.sendto(buf, ("127.0.0.1", port))
            time.sleep(0.01)

    threading.Thread(target=spoofing, daemon=True).start()
    try:
        stats = bridge.run()
    finally:
        spoof.close()
    assert stats.control_cycles > 50 and any("system id conflict" in s for s in said)
    assert any("landed and disarmed" in s for s in said)


def test_other_systems_are_ignored_and_counted(fake: Any) -> None:
    _px4, port = fake(intruder=True)
    bridge = _bridge(port)
    stats = bridge.run()
    assert bridge.link.ignored > 10 and (42, 1) in bridge.link.ignored_from
    # the intruder's upside-down attitude never reached the controller: errors stayed tiny
    assert stats.max_red_deg < 5.0


def test_a_camera_heartbeat_of_the_same_system_is_not_the_autopilot(fake: Any) -> None:
    px4, port = fake(camera=True)
    bridge = _bridge(port, target_component=0)
    stats = bridge.run()
    assert bridge.link.heartbeat_component == 1 and stats.control_cycles > 50 and not px4.armed


def test_no_heartbeat_names_the_address() -> None:
    port = _free_port()
    with pytest.raises(BridgeError) as info:
        _bridge(port, heartbeat_timeout=0.3).run()
    assert info.value.code == EXIT_NO_PEER and f"udpin:127.0.0.1:{port}" in str(info.value)


def test_refused_arm_is_a_named_handshake_error(fake: Any) -> None:
    _px4, port = fake(refuse_arm=True)
    with pytest.raises(BridgeError) as info:
        _bridge(port).run()
    assert info.value.code == EXIT_HANDSHAKE and "COMMAND_DENIED" in str(info.value) and "arm" in str(info.value)
    assert "Resolve system health failures" in str(info.value)  # PX4's reason is passed on


def test_reconnect_waits_for_the_peer_and_resumes(fake: Any) -> None:
    px4, port = fake()
    said: list[str] = []
    bridge = _bridge(port, peer_timeout=0.4, reconnect=True, say=said.append)

    def blackout(p: FakePx4) -> None:
        p.landed_state = 2  # in the air (the fake does not fly: its land detector says so)
        p.heartbeat_on = False
        p.telemetry_on = False
        time.sleep(0.8)
        p.telemetry_on = True
        p.heartbeat_on = True

    threading.Thread(
        target=lambda: (_wait_flying(bridge), blackout(px4)),
        daemon=True,
    ).start()
    stats = bridge.run()
    assert any("lost control mid-flight" in s for s in said)
    assert sum("armed; flying" in s for s in said) == 1  # flew, lost the peer, went on after it came back:
    assert any("resumed: mission time" in s for s in said)  # the same flight, not a second takeoff
    assert any("landed and disarmed" in s for s in said) and not px4.armed
    assert stats.control_cycles > 50


def _wait_flying(bridge: Bridge) -> None:
    while bridge.stage != "flying":
        time.sleep(0.005)
    time.sleep(0.2)


def test_leaving_offboard_mid_flight_stops_the_bridge(fake: Any) -> None:
    px4, port = fake()

    def switch_to_position_mode(p: FakePx4) -> None:
        p.offboard = False  # e.g. the pilot took over with RC

    err = _fly_then(px4, _bridge(port), switch_to_position_mode)
    assert err.code == EXIT_HANDSHAKE and "left OFFBOARD" in str(err)


def test_lockstep_peer_that_stops_answering_is_lost_not_held_forever(fake: Any) -> None:
    """Lockstep: no telemetry means the peer's clock stopped; after peer_timeout of wall clock, stop."""
    px4, port = fake()
    bridge = _bridge(port, lockstep=True, peer_timeout=0.5)

    def stop_answering(p: FakePx4) -> None:
        p.telemetry_on = False  # heartbeats continue

    t0 = time.monotonic()
    err = _fly_then(px4, bridge, stop_answering)
    assert err.code == EXIT_PEER_LOST and "no telemetry" in str(err)
    assert time.monotonic() - t0 < 5.0


def test_wrong_target_system_is_named_in_the_error(fake: Any) -> None:
    _px4, port = fake(sysid=5)
    with pytest.raises(BridgeError) as info:
        _bridge(port, heartbeat_timeout=0.6).run()
    msg = str(info.value)
    assert info.value.code == EXIT_NO_PEER and "system/component 5/1" in msg and "--target-system" in msg


def test_a_far_future_timestamp_neither_ends_the_mission_nor_drops_the_vehicle(fake: Any) -> None:
    """In real time the mission runs on this process's clock: one sample stamped an hour ahead is stale data
    (held over), the flight goes on and lands normally (it used to end the mission in the air, at idle thrust)."""
    px4, port = fake()
    said: list[str] = []
    bridge = _bridge(port, say=said.append)
    threading.Thread(target=lambda: (_wait_flying(bridge), setattr(px4, "future_once", True)), daemon=True).start()
    stats = bridge.run()
    assert not px4.future_once  # the sample stamped an hour ahead went out mid-flight
    # (whether a cycle saw it, and said "timestamp jumped", depends on whether the next sample came first)
    assert any("landed and disarmed" in s for s in said)
    assert stats.flight_time > 1.2  # the whole mission (takeoff 0.3 + settle 0.1 + 0.5 + 0.1 + land 0.3 s) was flown
