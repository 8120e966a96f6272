"""What tests share and that is not a test: child processes stopped by PID and free ports (`procs`), the
repository's paths (`paths`), a fake PX4 for the parameter protocol (`fake_px4_params`), MAVSDK-Python's examples
and their runner (`mavsdk_run`, ``mavsdk_examples/``), PX4's golden DDS-XRCE datagrams (`xrce_golden`).

Import as ``from tests.harness.procs import Proc`` (pytest puts the repository root on the path). The fixtures
built on these are in tests/conftest.py. Nothing outside tests/ imports this package.
"""
