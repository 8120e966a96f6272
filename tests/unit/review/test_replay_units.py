"""Replay encodes with the units the flight used: PX4's allocator units once the bridge read its CA_ROTOR*
(metadata record ``tiltlink.px4``), else the config's. A flight against the SITL's PX4 reads CT = 3.4 as float32,
so PX4's thrust unit is 13.599999999999998 N, not 4 x 3.4 = 13.6 N: every thrust command differs in its last bit."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.harness.paths import ROOT
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions, VehicleState
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.link.mavlink.outputs import OutputEncoder
from tiltlink.log import CycleRecord
from tiltlink.log.metadata import flight_metadata
from tiltlink.log.read import read_log
from tiltlink.log.recorder import Recorder
from tiltlink.px4.units import AllocatorUnits
from tiltlink.px4.vehicle_check import METADATA
from tiltlink.review.replay import ReplayError, replay

CONFIG = load_config(ROOT / "configs" / "hummingbird.toml")
UNITS = AllocatorUnits(0.8174154390516492, 0.8174154390516487, 0.21759999999999985, 13.599999999999998)


def _record(path: Path, mode: str, units: AllocatorUnits | None, units_text: str | None = None) -> Path:
    meta = flight_metadata(CONFIG, ControllerOptions(), output=mode, scenario="hover", max_rate=30.0)
    ctl, enc = Controller(CONFIG), OutputEncoder(mode, CONFIG.geometry)
    mission = Mission(make_scenario("hover", duration=0.5), takeoff=0.5, settle=0.2, land=0.5)
    with Recorder(path, meta) as rec:
        if units is not None:
            enc.use_units(units)
            rec.metadata(METADATA, {"rate_gains": "keep", "units": units_text or units._asdict()})
        for k in range(50):
            t = k * 0.004
            state = VehicleState(t, (0.0, 0.0, 0.01 * k), (0.0, 0.0, 0.1), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            ref = mission.reference(t)
            out = ctl.step(state, ref)
            timing = {"period_s": 0.004, "compute_s": 1e-4, "telemetry_age_s": 2e-4, "late": False}
            rec.cycle(CycleRecord(round(t * 1e9), state, ref, out, "takeoff", enc.commands(out), timing))  # type: ignore[arg-type]
    return path


@pytest.mark.parametrize("mode", ["rates", "torque-thrust"])
def test_a_flight_encoded_in_px4s_units_replays_bit_for_bit(tmp_path: Path, mode: str) -> None:
    result = replay(read_log(_record(tmp_path / "px4.mcap", mode, UNITS)))
    assert result.mismatch is None and result.matched == result.cycles == 50


def test_a_flight_without_px4s_units_replays_with_the_configs(tmp_path: Path) -> None:
    result = replay(read_log(_record(tmp_path / "sim.mcap", "rates", None)))
    assert result.mismatch is None and result.matched == 50


def test_unreadable_units_cannot_be_replayed(tmp_path: Path) -> None:
    log = read_log(_record(tmp_path / "bad.mcap", "rates", UNITS, units_text='{"thrust": 13.6}'))
    with pytest.raises(ReplayError, match="units"):
        replay(log)
