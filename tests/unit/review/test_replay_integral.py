"""`tiltlink replay` of a flight with the position integral on: its state is carried from cycle to cycle on the
recorded controller clock, so the flight reproduces bit for bit; replayed without it, it does not."""

from __future__ import annotations

from pathlib import Path

from tiltlink.control.controller import ControllerOptions
from tiltlink.experiments.synthetic_flight import demo_flight, demo_metadata
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.review.replay import replay

ON = ControllerOptions(position_integral=True)


def test_a_flight_with_the_integral_replays_bit_for_bit(tmp_path: Path) -> None:
    path = tmp_path / "integral.mcap"
    with Recorder(path, demo_metadata(options=ON)) as rec:
        demo_flight(rec, cycles=2500, options=ON)
    log = read_log(path)
    assert log.messages("/tiltlink/state")[0]["t_control"] == 0.0
    result = replay(log)
    assert result.ok and result.matched == 2500
    off = replay(log, options=ControllerOptions())
    assert not off.ok and off.mismatch is not None
