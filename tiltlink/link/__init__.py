"""Vehicle links: the ``VehicleLink`` interface the bridge uses, the link-neutral telemetry state, the one frames
module (NED/FRD <-> the paper's frames), and the implementations (``mavlink/``)."""
