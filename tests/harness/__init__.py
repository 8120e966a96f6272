"""What tests share and that is not a test, one module per thing:

- `procs`: child processes stopped by PID (`Proc`), free ports, `PYTHON`; `paths`: `ROOT`, `CONFIGS`;
- fake peers and the SITL in tests: `fake_px4_flight` (a fake PX4 on UDP for the bridge's handshake and safety
  paths), `fake_px4_params` (PX4's parameter protocol), `autopilot_process` (``python -m sitl autopilot`` and a raw
  pymavlink client), `autopilot_client` (the SITL's autopilot core in process), `failsafe_core`, `sitl_vehicles`,
  `sitl_roles` (the command lines of the SITL's XRCE and Zenoh PX4 roles, started by the ``sitl_procs`` fixture);
- MAVSDK-Python's examples (``mavsdk_examples/``, verbatim upstream) and their runner `mavsdk_run`;
- data and checks: `xrce_golden` (PX4's DDS-XRCE datagrams), `hand_log` (a log with hand-computed review numbers),
  `synthetic_log` (a log known in closed form),
  `attitude_sim`, `figure_checks`, `schema_check`.

Import as ``from tests.harness.procs import Proc`` (pytest puts the repository root on the path). The fixtures
built on these are in tests/conftest.py. Nothing outside tests/ imports this package.
"""
