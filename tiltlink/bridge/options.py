"""What ``tiltlink run`` configures for one flight, the exit codes, and the one error type that ends a flight."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

DEFAULT_RATE = {"motors": 1000.0, "torque-thrust": 250.0, "rates": 250.0}

# Exit codes (one per failure class; 0 = flew and landed).
EXIT_OK = 0
EXIT_USAGE = 2
EXIT_NO_PEER = 3
EXIT_PEER_LOST = 4
EXIT_HANDSHAKE = 5
EXIT_TELEMETRY = 6
EXIT_INTERRUPTED = 130


class BridgeError(RuntimeError):
    """A failure that ends the flight: one clear message and the process exit code."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


class TelemetryLost(BridgeError):
    def __init__(self, message: str) -> None:
        super().__init__(message, EXIT_TELEMETRY)


class Interrupted(BridgeError):
    def __init__(self, message: str) -> None:
        super().__init__(message, EXIT_INTERRUPTED)


@dataclass(frozen=True)
class BridgeOptions:
    """What ``tiltlink run`` configures. Times in [s], rates in [Hz]."""

    output: str = "motors"  # motors | torque-thrust | rates
    connect: str | None = None  # None: the link's default for the output mode
    rate: float | None = None  # control rate; None: DEFAULT_RATE[output]
    lockstep: bool = True  # peer advances one step per setpoint (False: real time, timer-driven)
    law: str = "tilt"
    allocation: str = "prioritized"
    max_age: float = 0.05  # attitude/rates staleness [s]
    max_position_age: float = 0.1  # position/velocity staleness [s] (never below max_age)
    max_position: float = 1.0e4  # telemetry plausibility: |x|, |y|, |z| [m]
    max_speed: float = 100.0  # [m/s] per axis
    max_body_rate: float = 35.0  # [rad/s] per axis
    grace: float = 0.2
    peer_timeout: float = 1.5
    heartbeat_timeout: float = 10.0
    target_system: int = 1
    target_component: int = 0  # 0: any component of the target system
    reconnect: bool = False
    prestream: float = 0.5  # setpoints streamed before OFFBOARD / arming [s of flight clock]
    max_rate: float = 30.0  # rates-mode clamp [rad/s]
    land_speed: float = 0.5  # Ctrl-C landing descent [m/s]
    telemetry_rate: float | None = None  # requested telemetry rate; None: the control rate
    busy_poll: bool = False  # spin on non-blocking reads instead of sleeping in select (lower latency, 1 core)
    zenoh_domain: int = 0  # Zenoh links: PX4's ZENOH_DOMAIN_ID (the first key segment)
    embed_router: bool = True  # Zenoh links: run the router in this process when none answers (--no-router: off)
    signing_key: bytes | None = field(default=None, repr=False)  # MAVLink 2 signing key (32 bytes); None: off
    zenoh_config: str | None = None  # Zenoh links: a Zenoh JSON5 config file for the session (TLS, access control)
    px4_version: str | None = None  # uXRCE-DDS links: PX4's layouts of this version (None: from PX4's topic names)
    thrust_hint: bool = True  # uORB links, motors: vehicle_thrust_setpoint beside actuator_motors (PX4's land detector)
    vehicle_check: bool = True  # read PX4's parameters at connect time; refuse a config PX4's CA_ROTOR* contradict
    px4_rate_gains: str = "keep"  # keep | match (PX4's rate loop set to the law's K_d, restored at the end)
    params_file: str | None = None  # where the originals go before any PARAM_SET (logs/<run>-px4-params.json)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def control_rate(self) -> float:
        return float(self.rate or DEFAULT_RATE[self.output])


__all__ = [
    "DEFAULT_RATE",
    "EXIT_HANDSHAKE",
    "EXIT_INTERRUPTED",
    "EXIT_NO_PEER",
    "EXIT_OK",
    "EXIT_PEER_LOST",
    "EXIT_TELEMETRY",
    "EXIT_USAGE",
    "BridgeError",
    "BridgeOptions",
    "Interrupted",
    "TelemetryLost",
]
