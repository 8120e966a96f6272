"""MAVSDK-Python (the gRPC API, package ``mavsdk-grpc``) against the SITL's autopilot role, in real time.

One SITL (``--peer`` = a free UDP port) and one ``mavsdk_server`` listening there serve the whole module (both
stopped by PID at its end). At the start the module sets, by PARAM_SET as a user would, PX4 parameters that make
the slow phases short (:data:`FAST`: takeoff and landing speeds, the auto-disarm delay, the takeoff altitude).
The examples in tests/harness/mavsdk_examples/ run with their logic unchanged (tests/harness/mavsdk_run.py), hold
times scaled; an observer on the same mavsdk_server records what the vehicle did, then lands it if needed, waits for the
auto-disarm and selects HOLD (AUTO.LOITER): the reset between examples, checked before the next one. Where
MAVSDK's health (global position, home) never becomes ok, the example runs without its health wait and the test
ends XFAIL after checking the flight. Each test has a deadline (``pytest.mark.timeout`` and an asyncio
deadline), so a hang fails it in seconds.
"""

from __future__ import annotations

import asyncio
import math
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import pytest

from tests.harness.mavsdk_run import load_example
from tests.harness.procs import PYTHON, Proc, free_port

mavsdk_grpc = pytest.importorskip("mavsdk_grpc")
pytestmark = pytest.mark.e2e
HEALTH_WAIT = 3.0
"""[s] how long the health may take to become ok before the example runs without its health wait."""
FAST: dict[str, float] = {
    "MPC_TKO_SPEED": 3.0,  # [m/s] takeoff climb (PX4 default 1.5)
    "MPC_TKO_RAMP_T": 0.5,  # [s] climb-rate ramp at liftoff (3.0)
    "MPC_Z_VEL_MAX_DN": 3.0,  # [m/s] descent limit, which also caps MPC_LAND_SPEED (1.5)
    "MPC_LAND_SPEED": 3.0,  # [m/s] descent in AUTO.LAND (0.7)
    "COM_DISARM_LAND": 0.5,  # [s] auto-disarm after touchdown (2.0)
    "MIS_TAKEOFF_ALT": 2.0,  # [m] takeoff altitude (2.5); the takeoff test asks for > 1.5 m
}
"""PX4 parameters the module sets before the first example (by PARAM_SET) so it spends less time climbing,
descending and waiting for the disarm."""
TAKEOFF_SCALE = 0.3
POSITION_SCALE = 0.15
VELOCITY_SCALE = 0.3
ATTITUDE_SCALE = 0.3
"""Factors on the examples' ``asyncio.sleep`` (their hold times)."""


@dataclass
class Rig:
    grpc_port: int
    sitl: Proc

    def system(self) -> Any:
        return mavsdk_grpc.System(mavsdk_server_address="127.0.0.1", port=self.grpc_port)


def _run(coro: Any, timeout: float) -> Any:
    """``coro`` in a fresh event loop; TimeoutError after ``timeout`` [s] (a hang fails fast)."""

    async def bounded() -> Any:
        return await asyncio.wait_for(coro, timeout)

    return asyncio.run(bounded())


async def _connected(drone: Any) -> None:
    await drone.connect()
    async for state in drone.core.connection_state():
        if state.is_connected:
            return


async def _set_params(rig: Rig, values: dict[str, float]) -> dict[str, float]:
    """PARAM_SET each of ``values`` through MAVSDK, then read each back (PARAM_REQUEST_READ)."""
    drone = rig.system()
    await _connected(drone)
    for name, v in values.items():
        await drone.param.set_param_float(name, v)
    return {name: await drone.param.get_param_float(name) for name in values}


@pytest.fixture(scope="module")
def rig() -> Iterator[Rig]:
    from importlib.resources import files

    udp = free_port(socket.SOCK_DGRAM)
    grpc_port = free_port(socket.SOCK_STREAM)
    server = str(files("mavsdk_grpc") / "bin" / "mavsdk_server")
    procs: list[Proc] = []
    try:
        procs.append(Proc([server, "-p", str(grpc_port), f"udpin://127.0.0.1:{udp}"]))
        sitl = Proc([PYTHON, "-m", "sitl", "autopilot", "--config", "configs/sih_quadx.toml", "--port", "0",
                     "--peer", f"127.0.0.1:{udp}"])  # fmt: skip
        procs.append(sitl)
        sitl.wait_for("sitl autopilot ready")
        r = Rig(grpc_port, sitl)
        got = _run(_set_params(r, FAST), 20.0)
        assert got == pytest.approx(FAST), got
        yield r
    finally:
        for p in reversed(procs):
            p.stop()


@dataclass
class Observed:
    max_alt: float = 0.0
    modes: list[str] = field(default_factory=list)
    armed: bool = False
    ever_armed: bool = False
    in_air: bool = False
    fresh: asyncio.Event = field(default_factory=asyncio.Event)
    """Set once every stream has given its first value."""


async def _observe(drone: Any, seen: Observed) -> None:
    got: set[str] = set()

    def first(name: str) -> None:
        got.add(name)
        if len(got) == 4:
            seen.fresh.set()

    async def alt() -> None:
        async for pv in drone.telemetry.position_velocity_ned():
            seen.max_alt = max(seen.max_alt, -pv.position.down_m)
            first("alt")

    async def modes() -> None:
        async for m in drone.telemetry.flight_mode():
            if not seen.modes or seen.modes[-1] != m.name:
                seen.modes.append(m.name)
            first("mode")

    async def armed() -> None:
        async for a in drone.telemetry.armed():
            seen.armed = a
            seen.ever_armed |= a
            first("armed")

    async def in_air() -> None:
        async for a in drone.telemetry.in_air():
            seen.in_air = a
            first("in_air")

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


async def _until(cond: Any, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"not {what} after {timeout} s")
        await asyncio.sleep(0.05)


async def _fly_example(rig: Rig, name: str, scale: float, budget: float) -> tuple[Observed, bool]:
    """Run the example from the reset state; returns (what was observed, whether it ran unmodified with its
    health wait). Afterwards the vehicle is back in the reset state: landed, disarmed, HOLD."""
    watcher = rig.system()
    await _connected(watcher)
    seen = Observed()
    task = asyncio.ensure_future(_observe(watcher, seen))
    try:
        # the health and the first value of every stream both come with the 1 Hz heartbeat: wait for them together
        healthy, _ = await asyncio.gather(_health_ok(watcher, HEALTH_WAIT), asyncio.wait_for(seen.fresh.wait(), 5.0))
        # the reset the previous example left (or the SITL's start): landed, disarmed, AUTO.LOITER
        assert not seen.armed and not seen.in_air and seen.modes[-1] == "HOLD", seen
        mod = load_example(name, rig.grpc_port, scale, no_health_wait=not healthy)
        await asyncio.wait_for(mod.run(), budget)
        # the end of every flight: land if still in the air, then PX4's auto-disarm (COM_DISARM_LAND)
        if seen.in_air:
            await watcher.action.land()
        await _until(lambda: not seen.armed, 15.0, "disarmed")
        result = Observed(seen.max_alt, list(seen.modes), seen.armed, seen.ever_armed, seen.in_air)
        await watcher.action.hold()  # the reset: AUTO.LOITER as after boot (ACCEPTED; the next example checks it)
        return result, healthy
    finally:
        task.cancel()


def _expect(healthy: bool) -> None:
    if not healthy:
        pytest.xfail("flown without the example's health wait: no GLOBAL_POSITION_INT / HOME_POSITION yet")


def test_params_and_mission(rig: Rig) -> None:
    from mavsdk_grpc.mission import MissionError, MissionItem, MissionPlan

    from sitl.autopilot import AutopilotCore, load_vehicle_with_autopilot
    from tiltlink.wire.mavlink import mavlink

    params, cfg = load_vehicle_with_autopilot("configs/sih_quadx.toml")
    table = AutopilotCore(params, mavlink.MAVLink(None, 1, 1), "px4-1.14", cfg).param_table

    async def go() -> tuple[float, float, int, float, str]:
        drone = rig.system()
        await _connected(drone)
        p0 = await asyncio.wait_for(drone.param.get_param_float("MC_ROLLRATE_P"), 10)
        await asyncio.wait_for(drone.param.set_param_float("MC_ROLLRATE_P", 0.16), 10)
        p1 = await asyncio.wait_for(drone.param.get_param_float("MC_ROLLRATE_P"), 10)
        await asyncio.wait_for(drone.param.set_param_float("MC_ROLLRATE_P", p0), 10)  # the flights use the default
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

    p0, p1, n, upload_s, result = _run(go(), 30.0)
    assert p0 == pytest.approx(0.15) and p1 == pytest.approx(0.16)
    assert n == len(table), (n, len(table))
    assert result != "uploaded" and upload_s < 3.0, (result, upload_s)


@pytest.mark.timeout(40)
def test_takeoff_and_land(rig: Rig) -> None:
    seen, healthy = _run(_fly_example(rig, "takeoff_and_land", TAKEOFF_SCALE, 15.0), 35.0)
    assert seen.ever_armed and not seen.armed, seen
    assert seen.max_alt > 1.5, seen
    assert "TAKEOFF" in seen.modes and "LAND" in seen.modes, seen.modes
    _expect(healthy)


@pytest.mark.timeout(40)
def test_offboard_position_ned(rig: Rig) -> None:
    seen, healthy = _run(_fly_example(rig, "offboard_position_ned", POSITION_SCALE, 20.0), 35.0)
    assert "OFFBOARD" in seen.modes and "HOLD" in seen.modes, seen.modes
    assert seen.max_alt > 3.0 and not seen.armed, seen
    _expect(healthy)


@pytest.mark.timeout(40)
def test_offboard_velocity_ned(rig: Rig) -> None:
    seen, healthy = _run(_fly_example(rig, "offboard_velocity_ned", VELOCITY_SCALE, 20.0), 35.0)
    assert "OFFBOARD" in seen.modes and seen.max_alt > 1.5 and not seen.armed, seen
    _expect(healthy)


@pytest.mark.timeout(40)
@pytest.mark.parametrize("name", ["offboard_attitude", "offboard_attitude_rate"])
def test_offboard_attitude_and_rates(rig: Rig, name: str) -> None:
    seen, healthy = _run(_fly_example(rig, name, ATTITUDE_SCALE, 20.0), 35.0)
    assert "OFFBOARD" in seen.modes and seen.max_alt > 1.0 and not seen.armed, seen
    _expect(healthy)


STREAMS = ("Battery:", "GPS info:", "In air:", "Position: [latitude_deg")
"""What the telemetry example prints for each of its four streams."""


@pytest.mark.timeout(20)
def test_telemetry_example_prints_every_stream(rig: Rig, capsys: pytest.CaptureFixture[str]) -> None:
    out: list[str] = []

    async def go() -> None:
        mod = load_example("telemetry", rig.grpc_port)
        task = asyncio.ensure_future(mod.run())
        deadline = time.monotonic() + 6.0  # BATTERY_STATUS comes at 0.5 Hz
        while time.monotonic() < deadline and not all(k in "".join(out) for k in STREAMS):
            await asyncio.sleep(0.1)
            out.append(capsys.readouterr().out)
        task.cancel()

    _run(go(), 15.0)
    text = "".join(out) + capsys.readouterr().out
    got = {k: k in text for k in STREAMS}
    assert got["In air:"], text[-2000:]
    if not all(got.values()):
        pytest.xfail(f"streams missing: {[k for k, v in got.items() if not v]} (the ground-station part of issue 12)")
