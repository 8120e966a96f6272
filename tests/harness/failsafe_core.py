"""The SITL's autopilot core in process with a chosen failsafe action, its output discarded, and a function that
sends it decoded MAVLink messages."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sitl.autopilot import AutopilotConfig, AutopilotCore, load_vehicle_with_autopilot
from sitl.px4 import modes as pm
from tests.harness.paths import CONFIGS
from tiltlink.wire.mavlink import mavlink

SIH = CONFIGS / "sih_quadx.toml"


class NullSink:
    """A MAVLink output that discards what is written."""

    def write(self, buf: bytes) -> None:
        pass


def failsafe_core(failsafe: str) -> tuple[AutopilotCore, Callable[[Any], None]]:
    """The SIH quad-x's AutopilotCore with ``failsafe`` as its offboard-loss action, and its ``send(msg)``."""
    params, ap = load_vehicle_with_autopilot(SIH)
    ap = AutopilotConfig(ap.attitude, ap.rate, ap.scale_rate_gains, ap.airmode,
                         pm.CommanderParams(failsafe=pm.FailsafeAction(failsafe)), ap.rates_hz)  # fmt: skip
    core = AutopilotCore(params, mavlink.MAVLink(NullSink(), 1, 1), "px4-1.14", ap)
    enc, dec = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None)

    def send(msg: Any) -> None:
        core.handle(dec.parse_buffer(msg.pack(enc))[0])

    return core, send
