"""The Zenoh sessions' transmit queue and the set points' QoS: every key accepted by zenoh.Config, in both modes,
and a --zenoh-config file's own value kept."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import zenoh

from tiltlink.link.zenoh.session import SETPOINT_QOS, TRANSPORT, session_config

LOC = "tcp/127.0.0.1:7447"


def test_an_unknown_key_fails_so_a_misspelt_one_would_too() -> None:
    with pytest.raises(zenoh.ZError):
        zenoh.Config().insert_json5("transport/link/tx/queue/size/dat", "16")


@pytest.mark.parametrize("mode", ["client", "router"])
def test_the_transmit_queue_is_set_in_both_modes(mode: str) -> None:
    c = session_config(mode, LOC)
    for key, value in TRANSPORT.items():
        assert json.loads(c.get_json(key)) == value, key
    assert json.loads(c.get_json("transport/link/tx/queue/size/data")) > 2  # Zenoh's default: 2
    assert TRANSPORT["transport/link/tx/queue/congestion_control/block/wait_before_close"] <= 200_000  # bounded


def test_a_config_files_own_value_is_kept(tmp_path: Path) -> None:
    f = tmp_path / "z.json5"
    f.write_text("{transport: {link: {tx: {queue: {size: {data: 4}}}}}}")
    c = session_config("router", LOC, str(f))
    assert json.loads(c.get_json("transport/link/tx/queue/size/data")) == 4
    key = "transport/link/tx/queue/congestion_control/drop/wait_before_drop"
    assert json.loads(c.get_json(key)) == TRANSPORT[key]


def test_set_points_block_rather_than_drop_and_a_session_accepts_the_options() -> None:
    assert SETPOINT_QOS["congestion_control"] == zenoh.CongestionControl.BLOCK
    c = session_config("client", LOC)
    c.insert_json5("connect/endpoints", "[]")  # no router needed to declare a publisher
    c.insert_json5("mode", '"peer"')
    c.insert_json5("listen/endpoints", "[]")
    s = zenoh.open(c)
    try:
        pub = s.declare_publisher("0/fmu/in/actuator_motors", **SETPOINT_QOS)
        assert pub.congestion_control == zenoh.CongestionControl.BLOCK and pub.priority == zenoh.Priority.DATA
        pub.put(b"\x00\x01\x00\x00")
    finally:
        s.close()


def test_a_client_retries_a_lost_router_within_a_second() -> None:
    retry = json.loads(session_config("client", LOC).get_json("connect/retry"))
    assert retry["period_init_ms"] <= 200 and retry["period_max_ms"] <= 1000
