"""log: flight recording (MCAP), reading and export.

What the bridge and the experiments record through is `FlightRecorder` (`tiltlink.log.protocol`), one
`CycleRecord` per control cycle;
`tiltlink.log.recorder.Recorder` writes it to an MCAP file, `NullRecorder` records nothing.
"""

from tiltlink.log.cycle import CycleRecord, CycleTiming
from tiltlink.log.protocol import FlightRecorder, NullRecorder
from tiltlink.wire.record import WireEvent, WireRecord

__all__ = ["CycleRecord", "CycleTiming", "FlightRecorder", "NullRecorder", "WireEvent", "WireRecord"]
