"""log: flight recording (MCAP), reading and export.

What the bridge and the experiments record through is `FlightRecorder` (`tiltlink.log.protocol`);
`tiltlink.log.recorder.Recorder` writes it to an MCAP file, `NullRecorder` records nothing.
"""

from tiltlink.log.protocol import CycleTiming, FlightRecorder, NullRecorder
from tiltlink.wire.record import WireRecord

__all__ = ["CycleTiming", "FlightRecorder", "NullRecorder", "WireRecord"]
