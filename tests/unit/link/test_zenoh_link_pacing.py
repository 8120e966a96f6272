"""The Zenoh link's publication path without a session: a back-to-back burst of set points puts one, then the
newest; PX4's offboard-loss failsafe in vehicle_status while we send ends the flight as a lost peer."""

from __future__ import annotations

import time
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tiltlink.control.config import load_config
from tiltlink.link.errors import PeerLost
from tiltlink.link.zenoh.vehicle import ZenohLink
from tiltlink.wire.cdr import CDR_LE_HEADER
from tiltlink.wire.uorb import values
from tiltlink.wire.zenoh_names import ZENOH_TOPICS, encode_attachment

MOTORS = "/fmu/in/actuator_motors"


class _Pub:
    def __init__(self, sink: list[tuple[str, bytes]], topic: str) -> None:
        self.sink, self.topic = sink, topic

    def put(self, payload: bytes, attachment: bytes | None = None) -> None:
        self.sink.append((self.topic, payload))


def _link(rate: float = 100.0, lockstep: bool = False) -> tuple[ZenohLink, list[tuple[str, bytes]]]:
    geometry = load_config(ROOT / "configs" / "sih_quadx.toml").geometry
    link = ZenohLink("motors", geometry, "zenoh:tcp/127.0.0.1:1", control_rate=rate, lockstep=lockstep)
    puts: list[tuple[str, bytes]] = []
    topics = ("/fmu/in/offboard_control_mode", *link.setpoints.topics)
    link._pubs.update({t: _Pub(puts, t) for t in topics})  # what open() declares on a session
    return link, puts


def _motors(puts: list[tuple[str, bytes]]) -> list[float]:
    layout = ZENOH_TOPICS[MOTORS].layout
    return [layout.decode(p)["control"][0] for t, p in puts if t == MOTORS]


def test_a_burst_puts_the_first_set_point_then_only_the_newest() -> None:
    link, puts = _link(rate=100.0)  # spacing 7.5 ms
    for u in (0.1, 0.2, 0.3, 0.4):
        link.send_setpoint((u, u, u, u), 0, True)
    assert _motors(puts) == pytest.approx([0.1])
    time.sleep(0.0075)
    link.poll(0.05)  # returns once the held set point is due, although no sample arrives
    assert _motors(puts) == pytest.approx([0.1, 0.4])
    assert link.pacer.coalesced == 2


def test_in_lockstep_every_set_point_goes() -> None:
    link, puts = _link(lockstep=True)
    for u in (0.1, 0.2, 0.3):
        link.send_setpoint((u, u, u, u), 0, True)
    assert _motors(puts) == pytest.approx([0.1, 0.2, 0.3])


def _status(link: ZenohLink, nav_state: int, failsafe: bool) -> None:
    topic = ZENOH_TOPICS["/fmu/out/vehicle_status"]
    fields: dict[str, Any] = topic.layout.decode(CDR_LE_HEADER + bytes(topic.layout.size))
    fields.update(system_id=1, arming_state=values.ARMING_STATE_ARMED, nav_state=nav_state, failsafe=failsafe)
    link.feed(topic.name, topic.layout.encode(fields), encode_attachment(1, 0, bytes(16)))


def test_the_offboard_loss_failsafe_while_we_send_is_a_lost_peer_a_mode_switch_is_not() -> None:
    link, _ = _link()
    _status(link, values.NAV_STATE_OFFBOARD, False)
    link.poll(0.0)
    link.send_setpoint((0.5,) * 4, 0, True)
    _status(link, 4, False)  # a pilot's switch to AUTO.LOITER: the bridge's own check says so (not a stall)
    link.poll(0.0)
    _status(link, values.NAV_STATE_OFFBOARD, False)
    link.poll(0.0)
    _status(link, 4, True)
    with pytest.raises(PeerLost, match="stalled"):
        link.poll(0.0)
