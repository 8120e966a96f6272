"""What a ground station gets from the SITL autopilot (issue 12), in process: an AutopilotCore without sockets,
fed encoded messages and read back through pymavlink.

- PX4's parameters: the table, the protocol as PX4 answers it (bytewise INT32, ``_HASH_CHECK`` first,
  PARAM_ERROR), the SIH airframe's values, a PARAM_SET changing the behaviour at once.
- The onboard link's ground-station streams (GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION, BATTERY_STATUS,
  SYS_STATUS bits, VFR_HUD), AUTOPILOT_VERSION, and failing fast: FTP NAK, the mission protocol, long and
  refusal STATUSTEXTs.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sitl.autopilot.config import load_vehicle_with_autopilot
from sitl.autopilot.core import AutopilotCore
from sitl.autopilot.params import Param, ParamTable
from sitl.px4 import modes as pm
from sitl.px4.control import RateControl, RateGains
from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink
from tiltlink.wire.params import INT32, REAL32, decode_value, encode_value

SIH = ROOT / "configs" / "sih_quadx.toml"
HB = ROOT / "configs" / "hummingbird.toml"


class Client:
    """An AutopilotCore and a pymavlink client talking to it without sockets."""

    def __init__(self, config: Path = SIH) -> None:
        params, ap = load_vehicle_with_autopilot(config)
        self.out: list[bytes] = []
        self.core = AutopilotCore(params, mavlink.MAVLink(self, 1, 1), "px4-1.14", ap)
        self.enc, self.dec, self.rx = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None), mavlink.MAVLink(None)

    def write(self, buf: bytes) -> None:
        self.out.append(bytes(buf))

    def send(self, msg: Any) -> list[Any]:
        """Send one message; returns every message the autopilot sent in reply."""
        self.out.clear()
        self.core.handle(self.dec.parse_buffer(msg.pack(self.enc))[0])
        got: list[Any] = []
        for b in self.out:
            got += self.rx.parse_buffer(b) or []
        return got

    def param_set(self, name: str, value: float, ptype: int = REAL32) -> Any:
        (reply,) = [m for m in self.send(mavlink.MAVLink_param_set_message(1, 1, name.encode(),
                                                                            encode_value(value, ptype), ptype))
                    if m.get_type() in ("PARAM_VALUE", "PARAM_ERROR")]  # fmt: skip
        return reply

    def read(self, name: str = "", index: int = -1) -> Any:
        (reply,) = self.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), index))
        return reply


def value_of(m: Any) -> float:
    return decode_value(m.param_value, m.param_type)


def test_request_list_is_px4s_hash_first_then_alphabetical() -> None:
    c = Client()
    got = c.send(mavlink.MAVLink_param_request_list_message(1, 1))
    assert all(m.get_type() == "PARAM_VALUE" for m in got)
    n = len(c.core.param_table)
    assert len(got) == n + 1 and n >= 90
    assert (got[0].param_id, got[0].param_index, got[0].param_type) == ("_HASH_CHECK", 65535, INT32)
    assert [m.param_index for m in got[1:]] == list(range(n))
    names = [m.param_id for m in got[1:]]
    assert names == sorted(names) and all(m.param_count == n for m in got)
    assert value_of(got[0]) == c.core.param_table.hash_check()
    for required in ("MC_ROLLRATE_P", "MC_YAW_TQ_CUTOFF", "COM_OF_LOSS_T", "MIS_TAKEOFF_ALT", "MPC_XY_VEL_P_ACC",
                     "CA_ROTOR3_KM", "SIH_KDW", "MAV_SYS_ID", "MC_YR_INT_LIM", "MPC_Z_VEL_MAX_DN"):  # fmt: skip
        assert required in names


def test_int32_travels_bytewise_in_the_float_field() -> None:
    c = Client()
    m = c.read("MAV_SYS_ID")
    assert m.param_type == INT32 and struct.pack("<f", m.param_value) == struct.pack("<i", 1)
    assert m.param_value < 1e-40  # 1 as bytes reads 1.4e-45 as a float (PX4: NAV_RCL_ACT 2 reads 2.8e-45)
    assert encode_value(2, INT32) == pytest.approx(2.8e-45, rel=0.01)
    assert decode_value(encode_value(-7, INT32), INT32) == -7


def test_sih_airframe_values_are_px4s() -> None:
    t = Client().core.param_table
    expect = {
        "MC_ROLL_P": 4.0, "MC_PITCH_P": 4.0, "MC_YAW_P": 2.8, "MC_YAW_WEIGHT": 0.4,
        "MC_ROLLRATE_P": 0.15, "MC_ROLLRATE_I": 0.2, "MC_ROLLRATE_D": 0.003, "MC_ROLLRATE_K": 1.0,
        "MC_ROLLRATE_FF": 0.0, "MC_PITCHRATE_P": 0.15, "MC_RR_INT_LIM": 0.3, "MC_YAWRATE_P": 0.2,
        "MC_YAWRATE_I": 0.1, "MC_YAWRATE_D": 0.0, "MC_YAW_TQ_CUTOFF": 2.0, "MC_ROLLRATE_MAX": 220.0,
        "MC_YAWRATE_MAX": 200.0, "MC_AIRMODE": 0, "CA_METHOD": 2, "CA_ROTOR_COUNT": 4,
        "SIH_MASS": 1.0, "SIH_IXX": 0.025, "SIH_IZZ": 0.03, "SIH_L_ROLL": 0.2, "SIH_L_PITCH": 0.2,
        "SIH_T_MAX": 5.0, "SIH_Q_MAX": 0.1, "SIH_T_TAU": 0.05, "SIH_KDV": 1.0, "SIH_KDW": 0.025,
        "COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 0, "MIS_TAKEOFF_ALT": 2.5, "MPC_XY_CRUISE": 5.0,
        "MPC_XY_P": 0.95, "MPC_Z_VEL_P_ACC": 4.0, "MPC_TILTMAX_AIR": 45.0, "MPC_Z_VEL_MAX_DN": 1.5,
    }  # fmt: skip
    for name, v in expect.items():
        assert t[name] == pytest.approx(v, rel=1e-6), name
    # rotors front-right, rear-left, front-left, rear-right (FRD, 0.2 m), KM + for CCW as PX4
    pos = [(t[f"CA_ROTOR{i}_PX"], t[f"CA_ROTOR{i}_PY"]) for i in range(4)]
    np.testing.assert_allclose(pos, [(0.2, 0.2), (-0.2, -0.2), (0.2, -0.2), (-0.2, 0.2)], atol=1e-7)
    assert [round(t[f"CA_ROTOR{i}_KM"], 6) for i in range(4)] == [0.05, 0.05, -0.05, -0.05]
    assert all(t[f"CA_ROTOR{i}_CT"] == pytest.approx(6.5) and t[f"CA_ROTOR{i}_AZ"] == -1.0 for i in range(4))


def test_reported_rate_gains_are_the_ones_the_rate_loop_uses() -> None:
    core = Client(HB).core  # hummingbird: PX4's defaults scaled to the vehicle
    t, g = core.param_table, core.rate_ctrl.gains
    assert t["MC_ROLLRATE_P"] == pytest.approx(g.p[0], rel=1e-6)
    assert t["MC_YAWRATE_I"] == pytest.approx(g.i[2], rel=1e-6)
    assert t["MC_ROLLRATE_P"] != pytest.approx(0.15)


def test_read_by_name_and_index_and_errors_as_px4() -> None:
    c = Client()
    m = c.read("COM_OF_LOSS_T")
    assert m.get_type() == "PARAM_VALUE" and value_of(m) == pytest.approx(1.0)
    by_index = c.read(index=m.param_index)
    assert by_index.param_id == "COM_OF_LOSS_T"
    assert c.read("_HASH_CHECK").param_index == 65535
    err = c.read("NOT_A_PARAM")
    assert err.get_type() == "PARAM_ERROR" and err.error == 1 and err.param_id == "NOT_A_PARAM"
    assert (err.target_system, err.target_component) == (255, 190)
    err = c.read(index=len(c.core.param_table))
    assert err.get_type() == "PARAM_ERROR" and err.error == 1


def test_set_answers_the_new_value_and_refuses_bad_ones() -> None:
    c = Client()
    h0 = c.core.param_table.hash_check()
    reply = c.param_set("MC_ROLLRATE_P", 0.16)
    assert reply.get_type() == "PARAM_VALUE" and value_of(reply) == pytest.approx(0.16)
    assert c.core.param_table.hash_check() != h0
    assert c.param_set("NO_SUCH_PARAM", 1.0).error == 1
    assert c.param_set("MC_ROLLRATE_P", 1e9).error == 2  # out of range
    assert c.param_set("MC_AIRMODE", 1.0, REAL32).error == 2  # wrong type (INT32)
    assert c.param_set("MC_AIRMODE", 3, INT32).error == 2  # out of range
    assert c.core.param_table["MC_ROLLRATE_P"] == pytest.approx(0.16)
    c.param_set("MC_ROLLRATE_P", 0.15)
    assert c.core.param_table.hash_check() == h0  # the hash follows the values only


def test_set_rate_gain_changes_the_rate_loop_at_once() -> None:
    c = Client()
    rc = c.core.rate_ctrl
    before = rc.update(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.001, landed=True)[0]
    c.param_set("MC_ROLLRATE_P", 0.3)
    rc.reset()
    after = rc.update(np.zeros(3), np.array([1.0, 0.0, 0.0]), 0.001, landed=True)[0]
    assert before == pytest.approx(0.15) and after == pytest.approx(0.3)


def test_set_failsafe_params_and_airmode_change_behaviour() -> None:
    c = Client()
    cm = c.core.commander
    c.param_set("COM_OF_LOSS_T", 0.3)
    c.param_set("COM_OBL_RC_ACT", 4, INT32)  # land
    assert cm.params.offboard_loss_timeout == pytest.approx(0.3) and cm.params.failsafe is pm.FailsafeAction.LAND
    cm.setpoint(0.0)
    cm.set_mode(pm.OFFBOARD, 0.0)
    cm.arm(0.0, landed=True)
    cm.update(1.2, landed=False)
    assert cm.mode == pm.OFFBOARD
    cm.update(1.31, landed=False)  # 0.3 s + 1 s
    assert cm.mode == pm.AUTO_LAND
    mix0 = c.core.mixer.mix(np.array([0.5, 0.0, 0.0, 0.1]), c.core.airmode)
    c.param_set("MC_AIRMODE", 2, INT32)
    mix2 = c.core.mixer.mix(np.array([0.5, 0.0, 0.0, 0.1]), c.core.airmode)
    assert c.core.airmode == 2 and not np.allclose(mix0, mix2)


def test_vehicle_params_accept_a_set_but_change_nothing() -> None:
    c = Client()
    reply = c.param_set("SIH_MASS", 2.0)
    assert value_of(reply) == pytest.approx(2.0) and c.core.param_table.param("SIH_MASS").vehicle  # type: ignore[union-attr]
    assert c.core.params.mass == 1.0 and c.core.vehicle.params.mass == 1.0


def test_table_checks_names_types_and_listeners() -> None:
    with pytest.raises(ValueError):
        ParamTable([Param("A", REAL32, 1.0), Param("A", REAL32, 2.0)])
    with pytest.raises(ValueError):
        Param("NAME_LONGER_THAN_16", REAL32, 1.0)
    seen: list[tuple[str, float]] = []
    t = ParamTable([Param("B", INT32, 1, 0, 5), Param("A", REAL32, 0.5, 0.0, 1.0)])
    t.listen(lambda n, v: seen.append((n, v)))
    assert t.names == ["A", "B"] and t.set("B", 2.5) == 2 and t.set("A", math.nan) == 2 and seen == []
    assert t.set("B", 4) == 0 and seen == [("B", 4.0)]


def test_yaw_torque_low_pass_as_mc_rate_control() -> None:
    """MC_YAW_TQ_CUTOFF: a first-order low-pass on the yaw torque only (time constant 1 / (2 pi fc))."""
    gains = RateGains(p=(0.15, 0.15, 0.2), i=(0.0, 0.0, 0.0), d=(0.0, 0.0, 0.0))
    rc = RateControl(gains, yaw_cutoff_hz=2.0)
    dt = 0.004
    err = np.array([1.0, 0.0, 1.0])
    ys = [rc.update(np.zeros(3), err, dt, landed=True) for _ in range(200)]
    assert ys[0][0] == pytest.approx(0.15)  # roll unfiltered
    tau = 1.0 / (2.0 * math.pi * 2.0)
    k = round(tau / dt)
    assert ys[k][2] == pytest.approx(0.2 * (1.0 - math.exp(-1.0)), rel=0.08)  # 63 % after one time constant
    assert ys[-1][2] == pytest.approx(0.2, rel=1e-3)
    off = RateControl(gains).update(np.zeros(3), err, dt, landed=True)
    assert off[2] == pytest.approx(0.2)


# -- the ground-station streams ---------------------------------------------------------------------------
def _armed_climbing(c: Client, seconds: float) -> list[Any]:
    sp = mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, c.core.hover_thrust * 1.3)
    c.send(sp)
    assert [m.result for m in c.send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))
            if m.get_type() == "COMMAND_ACK"] == [0]  # fmt: skip
    c.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    got: list[Any] = []
    for _ in range(round(seconds / 0.004)):
        got += c.send(sp)
        c.out.clear()
        c.core.tick()
        for b in c.out:
            got += c.rx.parse_buffer(b) or []
    return got


def _stream(c: Client, seconds: float) -> list[Any]:
    c.out.clear()
    c.core.telemetry.start()
    c.core.advance(seconds)
    got: list[Any] = []
    for b in c.out:
        got += c.rx.parse_buffer(b) or []
    return got


def test_at_rest_a_ground_station_finds_px4s_streams_and_values() -> None:
    c = Client()
    got = _stream(c, 4.0)
    kinds = ("GLOBAL_POSITION_INT", "GPS_RAW_INT", "VFR_HUD", "SYS_STATUS", "HOME_POSITION", "BATTERY_STATUS")
    count = {t: sum(m.get_type() == t for m in got) for t in kinds}
    # 4 s at 50 / 8 / 10 / 5 / 0.5 / 0.5 Hz, the first of each at t = 0
    assert count == {
        "GLOBAL_POSITION_INT": 201, "GPS_RAW_INT": 33, "VFR_HUD": 41, "SYS_STATUS": 21,
        "HOME_POSITION": 3, "BATTERY_STATUS": 3,
    }  # fmt: skip
    last = {m.get_type(): m for m in got}
    gps, gpi, home = last["GPS_RAW_INT"], last["GLOBAL_POSITION_INT"], last["HOME_POSITION"]
    assert (gps.fix_type, gps.satellites_visible, gps.lat, gps.lon, gps.alt) == (3, 10, 473977420, 85455940, 488000)
    assert (gpi.lat, gpi.lon, gpi.alt, gpi.relative_alt) == (473977420, 85455940, 488000, 0)
    assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)
    bat = last["BATTERY_STATUS"]
    assert list(bat.voltages) == [16200] + [65535] * 9 and bat.current_battery == -1 and bat.battery_remaining == 100
    ss = last["SYS_STATUS"]
    assert (ss.onboard_control_sensors_present, ss.onboard_control_sensors_enabled) == (50348079, 50413615)
    assert ss.onboard_control_sensors_health == 320915519 and ss.voltage_battery == 16200 and ss.load == 140


def test_prearm_bit_clears_when_arming_would_be_refused() -> None:
    c = Client()
    c.send(mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 6, 0, 0, 0, 0, 0))  # OFFBOARD, no setpoints
    ss = [m for m in _stream(c, 0.5) if m.get_type() == "SYS_STATUS"][-1]
    assert ss.onboard_control_sensors_health == 320915519 & ~(1 << 28)


def test_position_velocity_heading_and_battery_follow_the_flight() -> None:
    c = Client()
    c.core.telemetry.start()
    got = _armed_climbing(c, 3.0)
    gpi = [m for m in got if m.get_type() == "GLOBAL_POSITION_INT"][-1]
    st = c.core.vehicle.state
    assert gpi.relative_alt == pytest.approx(st.p[2] * 1000.0, abs=30) and gpi.relative_alt > 500
    assert gpi.alt == pytest.approx(488000 + gpi.relative_alt, abs=2) and gpi.vz < -50  # climbing: NED vz < 0
    hud = [m for m in got if m.get_type() == "VFR_HUD"][-1]
    assert hud.climb > 0.5 and 40 <= hud.throttle <= 80
    bat = c.core.telemetry.battery
    assert 0.99 < bat.charge < 1.0  # drains slowly with thrust


def test_home_position_on_request_and_autopilot_version() -> None:
    c = Client()
    got = c.send(mavlink.MAVLink_command_long_message(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
    assert [m.get_type() for m in got] == ["COMMAND_ACK", "HOME_POSITION"] and got[0].result == 0
    got = c.send(mavlink.MAVLink_command_long_message(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0))
    av = got[-1]
    assert av.get_type() == "AUTOPILOT_VERSION" and av.capabilities == 0xE8FF
    assert av.flight_sw_version >> 16 == 0x010E  # 1.14


# -- failing fast -------------------------------------------------------------------------------------------
def test_ftp_is_refused_with_a_nak_at_once() -> None:
    c = Client()
    req = bytearray(251)
    req[0:2], req[3] = (7).to_bytes(2, "little"), 4  # seq 7, OpenFileRO "@PARAM/param.pck"
    req[12:28] = b"@PARAM/param.pck"
    got = c.send(mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, list(req)))
    (nak,) = [m for m in got if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    payload = bytes(nak.payload)
    assert int.from_bytes(payload[0:2], "little") == 8 and payload[3] == 129 and payload[5] == 4
    assert payload[4] == 2 and payload[12:14] == bytes((2, 2))  # MAV_FTP_ERR_FAILERRNO, errno ENOENT (as PX4)
    assert (nak.target_system, nak.target_component) == (255, 190)
    assert any(m.get_type() == "STATUSTEXT" and "FTP" in m.text for m in got)
    req[3] = 2  # ResetSessions: ACK
    (ack,) = [m for m in c.send(mavlink.MAVLink_file_transfer_protocol_message(0, 1, 1, list(req)))
              if m.get_type() == "FILE_TRANSFER_PROTOCOL"]  # fmt: skip
    assert bytes(ack.payload)[3] == 128


def test_mission_protocol_answers_at_once() -> None:
    c = Client()
    (count,) = c.send(mavlink.MAVLink_mission_request_list_message(1, 1, 2))
    assert (count.get_type(), count.count, count.mission_type) == ("MISSION_COUNT", 0, 2)
    got = c.send(mavlink.MAVLink_mission_count_message(1, 1, 3, 0))
    ack = next(m for m in got if m.get_type() == "MISSION_ACK")
    assert ack.type == 3 and ack.mission_type == 0  # MAV_MISSION_UNSUPPORTED
    assert any(m.get_type() == "STATUSTEXT" and "Mission upload refused" in m.text for m in got)
    (ack,) = c.send(mavlink.MAVLink_mission_clear_all_message(1, 1, 0))
    assert ack.get_type() == "MISSION_ACK" and ack.type == 0


def _reassemble(msgs: list[Any]) -> list[str]:
    texts: list[str] = []
    parts: dict[int, list[str]] = {}
    for m in msgs:
        if m.get_type() != "STATUSTEXT":
            continue
        if m.id == 0:
            texts.append(m.text)
            continue
        parts.setdefault(m.id, []).append(m.text)
        if len(m.text) < 50:
            texts.append("".join(parts.pop(m.id)))
    return texts


@pytest.mark.parametrize("length", [50, 51, 100, 137])
def test_long_statustext_goes_out_in_chunks(length: int) -> None:
    c = Client()
    text = ("Failsafe: " + "x" * 200)[:length]
    c.out.clear()
    c.core.statustext.send(4, text)
    got: list[Any] = []
    for b in c.out:
        got += c.rx.parse_buffer(b) or []
    assert _reassemble(got) == [text]
    if length > 50:
        assert all(m.id != 0 for m in got) and [m.chunk_seq for m in got] == list(range(len(got)))
        assert len(got) == length // 50 + 1  # a multiple of 50 ends with an empty chunk
    else:
        assert len(got) == 1 and got[0].id == 0


def test_refusals_reach_the_client_once_per_kind() -> None:
    c = Client()
    pos = mavlink.MAVLink_set_position_target_global_int_message(0, 1, 1, 6, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    first, second = c.send(pos), c.send(pos)
    (text,) = _reassemble(first)
    assert "not supported" in text and "SET_POSITION_TARGET_GLOBAL_INT" in text and second == []
    got = c.send(mavlink.MAVLink_command_long_message(1, 1, 31999, 0, 0, 0, 0, 0, 0, 0, 0))
    assert got[0].get_type() == "COMMAND_ACK" and got[0].result == 3
    assert "unsupported command" in _reassemble(got[1:])[0] and "31999" in _reassemble(got[1:])[0]


@pytest.mark.parametrize("stream", ["LOCAL_POSITION_NED", "ODOMETRY"])
def test_the_estimators_position_comes_no_faster_than_px4s_ekf_publishes_it(stream: str) -> None:
    """Asked for 250 Hz, as the bridge's control rate, PX4 sends its estimator's position at about 120 Hz."""
    c = Client()
    mid = getattr(mavlink, f"MAVLINK_MSG_ID_{stream}")
    (ack,) = [m for m in c.send(mavlink.MAVLink_command_long_message(1, 1, 511, 0, mid, 4000, 0, 0, 0, 0, 0))
              if m.get_type() == "COMMAND_ACK"]  # fmt: skip
    assert ack.result == 0
    got = [m for m in _stream(c, 1.0) if m.get_type() == stream]
    assert 110 <= len(got) <= 121
    (ack,) = [m for m in c.send(mavlink.MAVLink_command_long_message(1, 1, 511, 0, mid, 20000, 0, 0, 0, 0, 0))
              if m.get_type() == "COMMAND_ACK"]  # fmt: skip
    assert len([m for m in _stream(c, 1.0) if m.get_type() == stream]) == pytest.approx(50, abs=1)  # slower: as asked


def test_in_lockstep_each_periods_position_goes_out_before_its_attitude() -> None:
    """Lockstep at 250 Hz with the position at 100 Hz: the streams no faster than the control rate go out once at
    the end of each period, the position first, so a client's cycle (run on the attitude) never starts before the
    same period's position datagram; a real-time autopilot sends each at the sub-step it fell due in."""
    c = Client()
    for mid, interval_us in (
        (mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 4000),
        (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10000),
    ):
        c.send(mavlink.MAVLink_command_long_message(1, 1, 511, 0, mid, interval_us, 0, 0, 0, 0, 0))
    c.core.telemetry.step_period = c.core.control_period = 0.004
    c.core.substeps = round(0.004 / c.core.dt)
    c.out.clear()
    c.core.telemetry.start()
    periods: list[list[Any]] = []
    for _ in range(50):
        c.out.clear()
        c.core.tick()
        periods.append([m for b in c.out for m in (c.rx.parse_buffer(b) or [])
                        if m.get_type() in ("ATTITUDE_QUATERNION", "LOCAL_POSITION_NED")])  # fmt: skip
    with_position = [p for p in periods if any(m.get_type() == "LOCAL_POSITION_NED" for m in p)]
    assert len(with_position) in (20, 21)  # 100 Hz over 0.2 s
    for p in periods:
        assert [m.get_type() for m in p][-1:] == ["ATTITUDE_QUATERNION"]  # one attitude per period, last
    for p in with_position:
        assert p[0].get_type() == "LOCAL_POSITION_NED" and p[0].time_boot_ms == p[-1].time_boot_ms
