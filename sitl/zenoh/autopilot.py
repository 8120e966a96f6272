"""The autopilot behind PX4's Zenoh bridge: :class:`~sitl.uorb.autopilot.UorbAutopilot` with samples keyed by
Zenoh data key and payloads with the CDR encapsulation header, in the layouts of
:data:`tiltlink.wire.zenoh_names.ZENOH_PX4_VERSION`, published at :data:`~sitl.uorb.telemetry.ZENOH_RATES`.

The commander reads the vehicle's ground contact as landed by default (``land_detector="contact"``): the Zenoh
link does not send the thrust hint beside ``actuator_motors`` yet, and PX4's land detector would disarm it in
the air (``land_detector="px4"`` models that, as the XRCE role does by default).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sitl.autopilot.config import AutopilotConfig
from sitl.config import VehicleParams
from sitl.uorb.autopilot import UorbAutopilot
from sitl.uorb.telemetry import ZENOH_RATES, UorbTelemetry
from tiltlink.wire.cdr import CdrError
from tiltlink.wire.zenoh_names import ZENOH_INPUTS, ZENOH_TOPICS, ZenohTopic

__all__ = ["ZenohAutopilot", "ZenohPublish"]

ZenohPublish = Callable[[ZenohTopic, dict[str, Any]], None]
"""(topic, field values) -> None: the bridge encodes and puts it."""


class ZenohAutopilot(UorbAutopilot):
    """UorbAutopilot fed (Zenoh key, payload) samples; ``publish`` gets the Zenoh topic."""

    def __init__(
        self,
        params: VehicleParams,
        publish: ZenohPublish,
        *,
        sysid: int = 1,
        domain: int = 0,
        config: AutopilotConfig | None = None,
        control_rate_hz: float = 250.0,
        angular_velocity: bool = False,
        land_detector: str = "contact",
        distance_sensor: bool = False,
        silent: frozenset[str] = frozenset(),
        report: Callable[[str], None] | None = None,
    ) -> None:
        super().__init__(
            params, lambda name, fields: publish(ZENOH_TOPICS[name], fields), ZENOH_RATES, sysid=sysid,
            config=config, control_rate_hz=control_rate_hz, angular_velocity=angular_velocity,
            land_detector=land_detector, distance_sensor=distance_sensor, silent=silent, report=report,
        )  # fmt: skip
        self.domain = domain
        self._by_key = {topic.key(domain): topic for topic in ZENOH_INPUTS}

    @property
    def zenoh_telemetry(self) -> UorbTelemetry:
        return self.uorb_telemetry

    def receive(self, key: str, payload: bytes) -> bool:
        """One sample; True if it was a set point message (a lockstep tick). Never raises."""
        topic = self._by_key.get(key)
        if topic is None:
            self.count("sample on a key this autopilot does not subscribe to", key[:100])
            return False
        try:
            fields = topic.layout.decode(payload)
        except CdrError as exc:
            self.count(f"payload that could not be decoded on {topic.name}", str(exc)[:80])
            return False
        return self.receive_fields(topic.name, fields)
