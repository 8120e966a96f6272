"""The command lines of the SITL's PX4 roles the bridge tests fly against (``python -m sitl autopilot --link xrce``
or ``--link zenoh``), built once here for every e2e module. The ``sitl_procs`` fixture (tests/conftest.py) starts
them as `SitlProcess`es and stops each by its PID at teardown, even when the test fails.

The uXRCE-DDS client ends its time sync after ``XRCE_SYNC_SAMPLES`` good samples (PX4 takes 500, about 6 s): the
offset it finds is the same on loopback, and tests/unit/sitl/test_xrce_client.py checks PX4's 500.
"""

from __future__ import annotations

from pathlib import Path

from tests.harness.sitl_vehicles import SIH

RATE = 250.0
"""[Hz] the SITL's control rate in these tests (PX4's offboard rate over uORB links)."""

XRCE_SYNC_SAMPLES = 25
"""Good time-sync samples before the XRCE client's topics (PX4: 500)."""


def xrce_autopilot(agent_port: int, *extra: str, config: Path = SIH, lockstep: bool = True) -> list[str]:
    """``autopilot --link xrce``: PX4's uXRCE-DDS client of the agent at 127.0.0.1:``agent_port``."""
    argv = ["autopilot", "--link", "xrce", "--config", str(config), "--agent", f"127.0.0.1:{agent_port}",
            "--rate", f"{RATE:g}", "--xrce-sync-samples", str(XRCE_SYNC_SAMPLES), *extra]  # fmt: skip
    return [*argv, "--lockstep"] if lockstep else argv


def zenoh_autopilot(router_port: int, *extra: str, config: Path = SIH, lockstep: bool = True) -> list[str]:
    """``autopilot --link zenoh``: PX4's Zenoh bridge, a client of the router at tcp/127.0.0.1:``router_port``
    (retrying every 0.2 s until it answers)."""
    argv = ["autopilot", "--link", "zenoh", "--config", str(config), "--connect", f"tcp/127.0.0.1:{router_port}",
            "--retry", "0.2", "--rate", f"{RATE:g}", *extra]  # fmt: skip
    return [*argv, "--lockstep"] if lockstep else argv
