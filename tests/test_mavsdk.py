"""MAVSDK-Python (the gRPC API, package ``mavsdk-grpc``) against the SITL's autopilot role, in real time.

Each test starts its own SITL (``--peer`` = a free UDP port) and its own ``mavsdk_server`` listening there, both
stopped by PID. The examples in tests/mavsdk_examples/ run with their logic unchanged (tests/mavsdk_run.py), hold
times scaled; an observer on the same mavsdk_server records what the vehicle did, then lands it if needed and
waits for the disarm. Where MAVSDK's health (global position, home) never becomes ok, the example runs without
its health wait and the test ends XFAIL after checking the flight: those streams are the ground-station part of
issue 12.
"""

from __future__ import annotations

import asyncio
import math
import socket
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest

from tests.conftest import PYTHON, Proc, free_port
from tests.mavsdk_run import load_example

mavsdk_grpc = pytest.importorskip("mavsdk_grpc")
pytestmark = pytest.mark.e2e
HEALTH_WAIT = 3.0
"""[s] how long the health may take to become ok before the example runs without its health wait."""


@dataclass
class Rig:
    grpc_port: int
    sitl: Proc

    def system(self) -> Any:
        return mavsdk_grpc.System(mavsdk_server_address="127.0.0.1", port=self.grpc_port)


@pytest.fixture
def rig(spawn: Callable[..., Proc]) -> Iterator[Rig]:
    udp = free_port(socket.SOCK_DGRAM)
    grpc_port = free_port(socket.SOCK_STREAM)
    from importlib.resources import files

    server = str(files("mavsdk_grpc") / "bin" / "mavsdk_server")
    spawn([server, "-p", str(grpc_port), f"udpin://127.0.0.1:{udp}"])
    sitl = spawn([PYTHON, "-m", "sitl", "autopilot", "--config", "configs/sih_quadx.toml", "--port", "0",
                  "--peer", f"127.0.0.1:{udp}"])  # fmt: skip
    sitl.wait_for("sitl autopilot ready")
    yield Rig(grpc_port, sitl)


@dataclass
class Observed:
    max_alt: float = 0.0
    modes: list[str] = field(default_factory=list)
    armed: bool = False
    ever_armed: bool = False
    in_air: bool = False


async def _observe(drone: Any, seen: Observed) -> None:
    async def alt() -> None:
        async for pv in drone.telemetry.position_velocity_ned():
            seen.max_alt = max(seen.max_alt, -pv.position.down_m)

    async def modes() -> None:
        async for m in drone.telemetry.flight_mode():
            if not seen.modes or seen.modes[-1] != m.name:
                seen.modes.append(m.name)

    async def armed() -> None:
        async for a in drone.telemetry.armed():
            seen.armed = a
            seen.ever_armed |= a

    async def in_air() -> None:
        async for a in drone.telemetry.in_air():
            seen.in_air = a

    await asyncio.gather(alt(), modes(), armed(), in_air())


async def _health_ok(drone: Any, timeout: float) -> bool:
    async def wait() -> None:
        async for h in drone.telemetry.health():
            if h.is_global_position_ok and h.is_home_position_ok:
                return

    try:
        await asyncio.wait_for(wait(), timeout)
    except TimeoutError:
        return False
    return True


async def _fly_example(rig: Rig, name: str, scale: float, budget: float) -> tuple[Observed, bool]:
    """Run the example; returns (what was observed, whether it ran unmodified with its health wait)."""
    watcher = rig.system()
    await watcher.connect()
    seen = Observed()
    task = asyncio.ensure_future(_observe(watcher, seen))
    try:
        healthy = await _health_ok(watcher, HEALTH_WAIT)
        mod = load_example(name, rig.grpc_port, scale, no_health_wait=not healthy)
        await asyncio.wait_for(mod.run(), budget)
        # the end of every flight: land if still in the air, then PX4's auto-disarm (COM_DISARM_LAND)
        if seen.in_air:
            await watcher.action.land()
        deadline = time.monotonic() + 25.0
        while seen.armed and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        return seen, healthy
    finally:
        task.cancel()


def _run(coro: Any) -> Any:
    return asyncio.run(coro)


def _expect(healthy: bool) -> None:
    if not healthy:
        pytest.xfail("flown without the example's health wait: no GLOBAL_POSITION_INT / HOME_POSITION yet")


def test_takeoff_and_land(rig: Rig) -> None:
    seen, healthy = _run(_fly_example(rig, "takeoff_and_land", 0.5, 30.0))
    assert seen.ever_armed and not seen.armed, seen
    assert seen.max_alt > 1.5, seen
    assert "TAKEOFF" in seen.modes and "LAND" in seen.modes, seen.modes
    _expect(healthy)


def test_offboard_position_ned(rig: Rig) -> None:
    seen, healthy = _run(_fly_example(rig, "offboard_position_ned", 0.3, 40.0))
    assert "OFFBOARD" in seen.modes and "HOLD" in seen.modes, seen.modes
    assert seen.max_alt > 3.0 and not seen.armed, seen
    _expect(healthy)


def test_offboard_velocity_ned(rig: Rig) -> None:
    seen, healthy = _run(_fly_example(rig, "offboard_velocity_ned", 0.3, 30.0))
    assert "OFFBOARD" in seen.modes and seen.max_alt > 1.5 and not seen.armed, seen
    _expect(healthy)


@pytest.mark.parametrize("name", ["offboard_attitude", "offboard_attitude_rate"])
def test_offboard_attitude_and_rates(rig: Rig, name: str) -> None:
    seen, healthy = _run(_fly_example(rig, name, 0.5, 30.0))
    assert "OFFBOARD" in seen.modes and seen.max_alt > 1.0 and not seen.armed, seen
    _expect(healthy)


def test_telemetry_example_prints_every_stream(rig: Rig, capsys: pytest.CaptureFixture[str]) -> None:
    async def go() -> None:
        mod = load_example("telemetry", rig.grpc_port)
        task = asyncio.ensure_future(mod.run())
        await asyncio.sleep(6.0)
        task.cancel()

    _run(go())
    out = capsys.readouterr().out
    got = {k: k in out for k in ("Battery:", "GPS info:", "In air:", "Position: [latitude_deg")}
    assert got["In air:"], out[-2000:]
    if not all(got.values()):
        pytest.xfail(f"streams missing: {[k for k, v in got.items() if not v]} (the ground-station part of issue 12)")


def test_params_and_mission(rig: Rig) -> None:
    from mavsdk_grpc.mission import MissionError, MissionItem, MissionPlan

    from sitl.autopilot import AutopilotCore, load_vehicle_with_autopilot
    from sitl.mav import mavlink

    params, cfg = load_vehicle_with_autopilot("configs/sih_quadx.toml")
    table = AutopilotCore(params, mavlink.MAVLink(None, 1, 1), "px4-1.14", cfg).param_table

    async def go() -> tuple[float, float, int, float, str]:
        drone = rig.system()
        await drone.connect()
        async for state in drone.core.connection_state():
            if state.is_connected:
                break
        p0 = await asyncio.wait_for(drone.param.get_param_float("MC_ROLLRATE_P"), 10)
        await asyncio.wait_for(drone.param.set_param_float("MC_ROLLRATE_P", 0.16), 10)
        p1 = await asyncio.wait_for(drone.param.get_param_float("MC_ROLLRATE_P"), 10)
        allp = await asyncio.wait_for(drone.param.get_all_params(), 20)
        n = len(allp.int_params) + len(allp.float_params) + len(getattr(allp, "custom_params", []))
        nan = math.nan
        item = MissionItem(47.398, 8.546, 10, 5, True, nan, nan, MissionItem.CameraAction.NONE,
                           nan, nan, nan, nan, nan, MissionItem.VehicleAction.NONE)  # fmt: skip
        t0 = time.monotonic()
        result = "uploaded"
        try:
            await asyncio.wait_for(drone.mission.upload_mission(MissionPlan([item])), 15)
        except MissionError as exc:
            result = str(exc._result.result)
        return p0, p1, n, time.monotonic() - t0, result

    p0, p1, n, upload_s, result = _run(go())
    assert p0 == pytest.approx(0.15) and p1 == pytest.approx(0.16)
    assert n == len(table), (n, len(table))
    assert result != "uploaded" and upload_s < 3.0, (result, upload_s)
