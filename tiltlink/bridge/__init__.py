"""The bridge: the control loop between a ``VehicleLink`` and the pure controller (``loop``), its safety gate
(``safety``), the flight around it (``flight``) and its stages (``stages``), when cycles run (``scheduler``), what
happened (``stats``), and its options and exit codes."""

from tiltlink.bridge.flight import Bridge
from tiltlink.bridge.options import (
    EXIT_HANDSHAKE,
    EXIT_INTERRUPTED,
    EXIT_NO_PEER,
    EXIT_OK,
    EXIT_PEER_LOST,
    EXIT_TELEMETRY,
    EXIT_USAGE,
    BridgeError,
    BridgeOptions,
    Interrupted,
    TelemetryLost,
)
from tiltlink.bridge.stages import Stage

__all__ = [
    "EXIT_HANDSHAKE",
    "EXIT_INTERRUPTED",
    "EXIT_NO_PEER",
    "EXIT_OK",
    "EXIT_PEER_LOST",
    "EXIT_TELEMETRY",
    "EXIT_USAGE",
    "Bridge",
    "BridgeError",
    "BridgeOptions",
    "Interrupted",
    "Stage",
    "TelemetryLost",
]
