"""Golden vectors: bodies PX4 main (March 2026, SITL, SIH quad-x, instance 3, system id 4) sent and accepted
over uXRCE-DDS, whole UDP datagrams as captured. Each decodes with ``uorb.layout(..., "main")`` (through the body
framing, and through the Zenoh framing behind the encapsulation header) to the values PX4 meant, and
re-encodes to the same bytes, except pad bytes, which PX4 does not zero and this codec writes as zeros. Also
the Zenoh names PX4 main declared, checked with eclipse-zenoh's key-expression rules.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import pytest

from tiltlink.wire import uorb
from tiltlink.wire.cdr import CDR_LE_HEADER, Layout
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, entity_token, gid_for, node_token, parse_token, token_key

# (message, direction, datagram): WRITE_DATA = PX4 -> agent, DATA = agent -> PX4 (accepted by PX4)
DATAGRAMS = {
    "vehicle_odometry": (
        "VehicleOdometry",
        "81010f00070176000105121518d83c7b5263060018d83c7b52630600010101013cda31beec166b3d00785cbed6ff7f3f"
        "e2d5063aa4c9bf3af6a6d9ba0100004002197abd95d0193de7a707bc756020bc195daa3b53a9f9ba30f90c3de8810c3d"
        "62a5a93b7f67de3925efdd396a671a3d2e1b843c6288833cb51cab3a0b002ebb",
    ),
    "vehicle_status_v2": (
        "VehicleStatus",
        "810110000701550001061265d853387b52630600000000000000000000000000000000000100003d00785cbec0da0000"
        "00000000040400047fe5fe7f7fc57e000000000100000001000000000000020401010101000000000000000001810c3d",
    ),
    "vehicle_attitude": (
        "VehicleAttitude",
        "810109000701350000ff10e518d83c7b5263060018d83c7b52630600d6ff7f3fe2d5063aa4c9bf3af6a6d9baf1ff7f3f"
        "014f072e01000c2c04afaeba01000000",
    ),
    "vehicle_command_ack_v1": (
        "VehicleCommandAck",
        "81010b0007011d0001011125b832f27a52630600d300000000000101000000003900b80000c9bf3a",
    ),
    "offboard_control_mode": (
        "OffboardControlMode",
        "810100000901130000328096000000000000000000000000000001",
    ),
    "actuator_motors": (
        "ActuatorMotors",
        "8101010009014800006e8186000000000000000022f83c7b526306000000000000000000000000000000000000000000"
        "0000c07f0000c07f0000c07f0000c07f0000c07f0000c07f0000c07f0000c07f",
    ),
    "vehicle_command 176": (
        "VehicleCommand",
        "8101e00009013c00005e814600000000000000000000803f0000c0400000000000000000000000000000000000000000"
        "0000000000000000b00000000401ff00be000001",
    ),
    "vehicle_command 400": (
        "VehicleCommand",
        "8101e50009013c00005e814600000000000000000000803f000000000000000000000000000000000000000000000000"
        "0000000000000000900100000401ff00be000001",
    ),
    "vehicle_thrust_setpoint": (
        "VehicleThrustSetpoint",
        "81013209090120000066816600000000000000006fcc5d7c52630600000000000000000000000080",
    ),
    "vehicle_torque_setpoint": (
        "VehicleTorqueSetpoint",
        "8101330909012000006a817600000000000000006fcc5d7c52630600000000000000000000000000",
    ),
}
T_ODO = 0x000663527B3CD818  # [us] PX4's clock, in the agent's time after time sync
EXPECTED: dict[str, dict[str, Any]] = {
    "vehicle_odometry": {"timestamp": T_ODO, "timestamp_sample": T_ODO, "pose_frame": 1, "velocity_frame": 1,
                         "reset_counter": 11, "quality": 0},
    "vehicle_status_v2": {"arming_state": 1, "nav_state": 4, "nav_state_user_intention": 4, "nav_state_display": 4,
                          "nav_state_timestamp": 56000, "vehicle_type": 1, "system_type": 2, "system_id": 4,
                          "component_id": 1, "failsafe": False, "gcs_connection_lost": True,
                          "safety_button_available": True, "pre_flight_checks_pass": True},
    "vehicle_attitude": {"timestamp": T_ODO, "timestamp_sample": T_ODO, "quat_reset_counter": 1},
    "vehicle_command_ack_v1": {"command": 211, "result": 0, "target_system": 57, "target_component": 184,
                               "from_external": False},
    "offboard_control_mode": {"timestamp": 0, "position": False, "body_rate": False, "thrust_and_torque": False,
                              "direct_actuator": True},
    "actuator_motors": {"timestamp": 0, "timestamp_sample": 0x000663527B3CF822, "reversible_flags": 0},
    "vehicle_command 176": {"timestamp": 0, "param1": 1.0, "param2": 6.0, "param5": 0.0, "command": 176,
                            "target_system": 4, "target_component": 1, "source_system": 255,
                            "source_component": 190, "confirmation": 0, "from_external": True},
    "vehicle_command 400": {"param1": 1.0, "param2": 0.0, "command": 400, "target_system": 4,
                            "source_component": 190, "from_external": True},
    "vehicle_thrust_setpoint": {"timestamp": 0, "timestamp_sample": 0x000663527C5DCC6F},
    "vehicle_torque_setpoint": {"timestamp": 0, "xyz": (0.0, 0.0, 0.0)},
}  # fmt: skip


def _body(datagram: str) -> bytes:
    """The sample of a one-submessage datagram: after the 4-byte message header, the 4-byte submessage
    header, and the request id + object id (2 + 2 bytes) of WRITE_DATA / DATA."""
    raw = bytes.fromhex(datagram)
    assert raw[4] in (7, 9)  # WRITE_DATA, DATA
    length = int.from_bytes(raw[6:8], "little")
    return raw[12 : 8 + length]


def _pads(layout: Layout) -> list[int]:
    used = set()
    for f in layout.fields:
        size = struct.calcsize("<" + {"bool": "?", "float32": "f", "float64": "d"}.get(f.type, "B"))
        if f.type in ("uint16", "int16"):
            size = 2
        elif f.type in ("uint32", "int32"):
            size = 4
        elif f.type in ("uint64", "int64"):
            size = 8
        used.update(range(layout.offsets[f.name], layout.offsets[f.name] + size * max(f.count, 1)))
    return [i for i in range(layout.size) if i not in used]


@pytest.mark.parametrize("name", sorted(DATAGRAMS))
def test_px4s_bodies_decode_to_what_px4_meant(name: str) -> None:
    message, datagram = DATAGRAMS[name]
    layout = uorb.layout(message, "main")
    body = _body(datagram)
    assert len(body) == layout.size
    got = layout.decode_body(body)
    zenoh = layout.decode(CDR_LE_HEADER + body + b"\xee" * 26)  # the same body on Zenoh, with trailing bytes
    assert repr(zenoh) == repr(got)  # repr: NaN equals itself
    for field, value in EXPECTED[name].items():
        assert got[field] == value, field


@pytest.mark.parametrize("name", sorted(DATAGRAMS))
def test_px4s_bodies_re_encode_to_the_same_bytes_but_pads(name: str) -> None:
    message, datagram = DATAGRAMS[name]
    layout = uorb.layout(message, "main")
    body = _body(datagram)
    again = layout.encode_body(layout.decode_body(body))
    pads = _pads(layout)
    assert all(again[i] == 0 for i in pads)
    assert bytes(b for i, b in enumerate(again) if i not in pads) == bytes(
        b for i, b in enumerate(body) if i not in pads
    )


def test_px4s_float_values_in_the_golden_bodies() -> None:
    odo = uorb.layout("VehicleOdometry", "main").decode_body(_body(DATAGRAMS["vehicle_odometry"][1]))
    assert sum(x * x for x in odo["q"]) == pytest.approx(1.0, abs=1e-5)  # a unit quaternion, w first
    assert odo["q"][0] == pytest.approx(0.9999975, abs=1e-6)
    att = uorb.layout("VehicleAttitude", "main").decode_body(_body(DATAGRAMS["vehicle_attitude"][1]))
    assert att["q"] == odo["q"]  # the same estimator sample
    motors = uorb.layout("ActuatorMotors", "main").decode_body(_body(DATAGRAMS["actuator_motors"][1]))
    assert motors["control"][:4] == (0.0,) * 4 and all(math.isnan(x) for x in motors["control"][4:])
    thrust = uorb.layout("VehicleThrustSetpoint", "main").decode_body(_body(DATAGRAMS["vehicle_thrust_setpoint"][1]))
    assert thrust["xyz"] == (0.0, 0.0, 0.0) and math.copysign(1.0, thrust["xyz"][2]) == -1.0  # -0.0: FRD up


def test_the_announced_version_and_the_wrong_layout() -> None:
    """vehicle_status_v2 is main's VehicleStatus; read as v1.16's (version 1) the pre-flight flag is wrong."""
    body = _body(DATAGRAMS["vehicle_status_v2"][1])
    assert uorb.layout_for_version("VehicleStatus", 2).decode_body(body)["system_id"] == 4
    assert uorb.layout_for_version("VehicleStatus", 2).decode_body(body)["pre_flight_checks_pass"] is True
    assert uorb.layout("VehicleStatus", "v1.16").decode_body(body)["pre_flight_checks_pass"] is False
    assert uorb.layout_for_version("VehicleCommandAck", 1) == uorb.layout("VehicleCommandAck", "main")


# -- Zenoh names as PX4 main declared them ---------------------------------------------------------------------
ODOMETRY_KEY = (
    "0/fmu/out/vehicle_odometry/px4_msgs::msg::dds_::VehicleOdometry_/"
    "RIHS01_4295b96ad312084aa35c84bdcec65ba2f57eb4f6a293d57d52d95acbe99ff817"
)
MOTORS_TOKEN = (
    "@ros2_lv/0/{zid}/0/11/MS/%/%/px4_aabbcc00000000000000000000000000/%fmu%in%actuator_motors/"
    "px4_msgs::msg::dds_::ActuatorMotors_/RIHS01_78573ab1d26b08f3f494a16476cc896af5f8dceb64f6f723b4a2533ff2fbd321"
    "/::,7:,:,:,,"
)
ZID = "0123456789abcdef0123456789abcdef"


def test_zenoh_keys_and_tokens_as_px4_writes_them() -> None:
    assert ZENOH_TOPICS["/fmu/out/vehicle_odometry"].key(0) == ODOMETRY_KEY
    gid = gid_for(1)
    assert gid.hex() == "aabbcc00000000000000000000000000"
    assert node_token(0, ZID, gid) == f"@ros2_lv/0/{ZID}/0/0/NN/%/%/px4_aabbcc00000000000000000000000000"
    motors = ZENOH_TOPICS["/fmu/in/actuator_motors"]
    token = entity_token(0, ZID, gid, motors, "MS")
    assert token == MOTORS_TOKEN.format(zid=ZID)
    ep = parse_token(token)
    assert ep is not None and (ep.kind, ep.topic, ep.zid) == ("MS", "/fmu/in/actuator_motors", ZID)
    assert ep.key == motors.key(0)
    assert parse_token(node_token(0, ZID, gid)) is None
    assert gid_for(2)[:3] == gid[:3] and gid_for(2)[3] == 1
    with pytest.raises(ValueError):
        entity_token(0, ZID, gid, motors, "MX")


def test_zenoh_names_are_canonical_key_expressions_for_eclipse_zenoh() -> None:
    zenoh = pytest.importorskip("zenoh")
    gid = gid_for(1)
    for t in ZENOH_TOPICS.values():
        key = zenoh.KeyExpr(t.key(3))
        assert str(key) == t.key(3)  # already canonical
        assert zenoh.KeyExpr(f"3/{t.name.lstrip('/')}/**").intersects(key)
        token = zenoh.KeyExpr(entity_token(3, ZID, gid, t, "MP" if t.direction == "out" else "MS"))
        assert zenoh.KeyExpr(token_key(3)).intersects(token)
        assert not zenoh.KeyExpr(token_key(0)).intersects(token)
