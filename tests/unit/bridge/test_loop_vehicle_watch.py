"""The loop's watch of the autopilot while flying (``ControlLoop.pump``): a disarm in the mission's landing is
PX4's land detector, a normal end; a disarm before it ends the flight with the reason. The watch reads the
mission phase only when the vehicle is not armed in OFFBOARD, so both sides of that are pinned here."""

from __future__ import annotations

import pytest

from tests.unit.bridge.test_loop_fake_link import FakeLink, _bridge
from tiltlink.bridge import EXIT_HANDSHAKE, Bridge, BridgeError, Stage
from tiltlink.bridge.loop import ControlLoop


class DisarmsAt(FakeLink):
    """Disarms by itself ``t_disarm`` [s] of mission time after arming."""

    def __init__(self, t_disarm: float) -> None:
        super().__init__()
        self.t_disarm = t_disarm
        self.loop: ControlLoop | None = None

    @property
    def armed(self) -> bool:
        loop = self.loop
        if loop is not None and loop.t_arm is not None and loop.clock() - loop.t_arm >= self.t_disarm:
            return False
        return self._armed


def _fly(t_disarm: float) -> Bridge:
    link = DisarmsAt(t_disarm)
    bridge = _bridge(link)
    link.loop = bridge.loop
    return bridge


def test_a_disarm_while_landing_is_a_normal_end() -> None:
    bridge = _fly(1.1)  # the mission lands from 1.0 s to 1.3 s
    bridge.run()
    assert "the autopilot disarmed after touchdown" in bridge.said  # type: ignore[attr-defined]
    assert bridge.loop.stage is Stage.DONE


def test_a_disarm_before_landing_ends_the_flight_with_the_reason() -> None:
    bridge = _fly(0.6)  # in the scenario
    with pytest.raises(BridgeError) as info:
        bridge.run()
    assert info.value.code == EXIT_HANDSHAKE and "autopilot disarmed during the flight" in str(info.value)
