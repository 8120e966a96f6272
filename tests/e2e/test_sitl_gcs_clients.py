"""End to end (issue 12): ``python -m sitl autopilot`` in real time against clients as PX4 meets them.

- Offboard-loss timing as observed on PX4: a 1.5 s setpoint gap leaves no trace; a stop switches to the
  failsafe 2.0 +- 0.3 s after the last setpoint (both profiles). Real time, as on PX4, since the gap is wall
  time; heartbeats are asked for at 50 Hz so the switch time is measured to 20 ms.
- MAVSDK 4 (health, telemetry, parameters, a mission upload refused at once; the flight examples are elsewhere).
- MAVProxy (a real ground station, headless, driven through its stdin): ``param fetch`` gets every parameter
  (its FTP attempt is refused at once), DO_SET_MODE OFFBOARD, arm/disarm, ``wp list`` answers 0.

Each test starts its own autopilot on free ports and stops every process by PID in ``finally``.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tiltlink.wire.mavlink import mavlink

pytestmark = pytest.mark.e2e

SIH = ROOT / "configs" / "sih_quadx.toml"
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def _udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start_sitl(peer_port: int, *extra: str) -> tuple[subprocess.Popen[str], tuple[str, int]]:
    cmd = [sys.executable, "-m", "sitl", "autopilot", "--config", str(SIH), "--port", "0",
           "--peer", f"127.0.0.1:{peer_port}", "--max-wall", "40", *extra]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, env=ENV, stderr=subprocess.PIPE, text=True)
    assert proc.stderr is not None
    ready = re.search(r"ready port=(\d+)", proc.stderr.readline())
    assert ready, "the SITL did not start"
    return proc, ("127.0.0.1", int(ready.group(1)))


def _stop(proc: subprocess.Popen[str], grace: float = 5.0) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)


class RealTimeClient:
    """A pymavlink client on a UDP socket that streams body-rate setpoints at 50 Hz when asked to."""

    def __init__(self, sock: socket.socket, addr: tuple[str, int]) -> None:
        self.sock, self.addr = sock, addr
        self.enc, self.dec = mavlink.MAVLink(None, 255, 190), mavlink.MAVLink(None)
        self.heartbeats: list[tuple[float, Any]] = []
        self.texts: list[str] = []
        self.acks: dict[int, int] = {}
        self.last_setpoint = 0.0

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.enc), self.addr)

    def pump(self, seconds: float, thrust: float | None) -> None:
        """For ``seconds`` of wall time: a setpoint every 20 ms (``thrust`` None: none), and read everything."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if thrust is not None:
                self.send(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 128, [1, 0, 0, 0], 0, 0, 0, thrust))
                self.last_setpoint = time.monotonic()
            time.sleep(0.02 if thrust is not None else 0.005)
            while True:
                try:
                    data = self.sock.recv(65535)
                except BlockingIOError:
                    break
                now = time.monotonic()
                for m in self.dec.parse_buffer(data) or []:
                    if m.get_type() == "HEARTBEAT":
                        self.heartbeats.append((now, m))
                    elif m.get_type() == "STATUSTEXT":
                        self.texts.append(m.text)
                    elif m.get_type() == "COMMAND_ACK":
                        self.acks[m.command] = m.result

    def command(self, cmd: int, *p: float) -> None:
        self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *[*p, 0, 0, 0, 0, 0, 0, 0][:7]))


@pytest.mark.parametrize("profile", ["px4-1.14", "px4-1.13"])
def test_setpoint_gap_leaves_no_trace_and_a_stop_switches_after_2_s(profile: str) -> None:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    proc, addr = _start_sitl(sock.getsockname()[1], "--profile", profile)
    try:
        c = RealTimeClient(sock, addr)
        c.pump(0.3, 0.6)
        c.command(511, 0, 20000)  # HEARTBEAT every 20 ms
        c.command(176, 1, 6, 0)
        c.pump(0.1, 0.6)
        c.command(400, 1)
        c.pump(0.6, 0.6)  # climb
        assert c.acks == {511: 0, 176: 0, 400: 0}
        c.heartbeats.clear()
        c.pump(1.5, None)  # the gap
        c.pump(0.5, 0.5)
        assert len(c.heartbeats) > 60
        assert {(m.base_mode, m.custom_mode, m.system_status) for _, m in c.heartbeats} == {(129, 0x00060000, 4)}
        assert not any("Failsafe" in t for t in c.texts)
        c.heartbeats.clear()
        switched: list[tuple[float, Any]] = []
        while not switched and time.monotonic() - c.last_setpoint < 3.0:  # stop for good
            c.pump(0.1, None)
            switched = [(t, m) for t, m in c.heartbeats if m.custom_mode != 0x00060000]
        assert switched, "no failsafe switch"
        t_switch, hb = switched[0]
        assert (hb.base_mode, hb.custom_mode, hb.system_status) == (157, 0x05040000, 5)  # AUTO.RTL, critical
        assert t_switch - c.last_setpoint == pytest.approx(2.0, abs=0.3)
    finally:
        _stop(proc)
        sock.close()


def _param_count() -> int:
    from sitl.autopilot.config import load_vehicle_with_autopilot
    from sitl.autopilot.param_defaults import build_params

    v, ap = load_vehicle_with_autopilot(SIH)
    return len(build_params(v, ap.attitude, ap.rate, ap.commander))


@pytest.mark.skipif(shutil.which("mavproxy.py") is None, reason="MAVProxy not installed (pip install mavproxy)")
def test_mavproxy_param_fetch_mode_arm_and_wp_list(tmp_path: Path) -> None:
    """MAVProxy 1.8 headless: its stdin is a pipe, so it reads commands line by line (``--cmd`` runs them
    before the link is up, ``--non-interactive`` reads none). Its own ``mode OFFBOARD`` fails inside MAVProxy
    against any PX4 (it hands pymavlink's PX4 mode tuple to set_mode: "required argument is not a float"), so
    the mode is set with ``long DO_SET_MODE 1 6 0``, the COMMAND_LONG a PX4 ground station sends."""
    port = _udp_port()
    sitl, _ = _start_sitl(port)
    mp = subprocess.Popen(["mavproxy.py", f"--master=udpin:127.0.0.1:{port}", f"--state-basedir={tmp_path}"],
                          stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          cwd=tmp_path, bufsize=1)  # fmt: skip
    lines: list[str] = []
    assert mp.stdout is not None and mp.stdin is not None
    threading.Thread(target=lambda: lines.extend(line.rstrip() for line in mp.stdout), daemon=True).start()  # type: ignore[union-attr]

    def expect(pattern: str, timeout: float = 5.0) -> re.Match[str]:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for line in list(lines):
                m = re.search(pattern, line)
                if m:
                    return m
            time.sleep(0.05)
        raise AssertionError(f"MAVProxy never printed {pattern!r}; it printed:\n" + "\n".join(lines))

    def cmd(text: str) -> None:
        mp.stdin.write(text + "\n")  # type: ignore[union-attr]
        mp.stdin.flush()  # type: ignore[union-attr]

    try:
        expect(r"online system 1", 10.0)
        t0 = time.monotonic()
        cmd("param fetch")
        got = expect(r"Received (\d+) parameters")
        fetch_s = time.monotonic() - t0
        assert int(got.group(1)) == _param_count()
        assert fetch_s < 3.0  # the FTP request is refused at once, not after MAVProxy's retries
        cmd("param show MC_ROLLRATE_P")
        expect(r"MC_ROLLRATE_P\s+0\.15")
        cmd("param set MC_ROLLRATE_P 0.16")
        time.sleep(0.5)  # MAVProxy's cache takes the autopilot's PARAM_VALUE answer in its own loop
        cmd("param show MC_ROLLRATE_P")
        expect(r"MC_ROLLRATE_P\s+0\.(16|15999)")  # float32 0.16 prints as 0.1599999964
        cmd("wp list")
        expect(r"Requesting 0 waypoints")
        cmd("arm throttle")
        expect(r"COMPONENT_ARM_DISARM: ACCEPTED")
        expect(r"^ARMED")
        cmd("disarm")
        expect(r"DISARMED")
        cmd("long DO_SET_MODE 1 6 0")
        expect(r"DO_SET_MODE: ACCEPTED")
        expect(r"Mode OFFBOARD")
    finally:
        _stop(mp, grace=0.5)  # type: ignore[arg-type]  (MAVProxy's shutdown takes seconds: not waited for)
        _stop(sitl)


def test_mavsdk_health_parameters_and_mission_fail_fast() -> None:
    """MAVSDK 4 (native binding, its asyncio wrapper): health all ok (SYS_STATUS bits incl. PREARM_CHECK, GPS,
    HOME_POSITION), position/home/GPS from the home point, get/set parameters (bytewise INT32), get_all_params
    with the SITL's count, and a mission upload refused at once with UNSUPPORTED."""
    import asyncio

    import mavsdk.asyncio as mavsdk_asyncio  # the dev extra declares mavsdk (the native 4.x binding)
    from mavsdk.asyncio.plugins.mission.mission import MissionAsync
    from mavsdk.asyncio.plugins.param.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry.telemetry import TelemetryAsync
    from mavsdk.plugins.mission import MissionError, MissionItem, MissionPlan

    port = _udp_port()
    sitl, _ = _start_sitl(port)

    async def run() -> None:
        config = mavsdk_asyncio.Configuration.create_with_component_type(mavsdk_asyncio.ComponentType.GROUND_STATION)
        async with mavsdk_asyncio.Mavsdk(config) as m:
            await m.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await m.first_autopilot(timeout_s=10.0)
            assert system is not None
            tel, par = TelemetryAsync(system), ParamAsync(system)
            for _ in range(40):
                h = await tel.health()
                if h.is_global_position_ok and h.is_home_position_ok and h.is_armable:
                    break
                await asyncio.sleep(0.1)
            assert h.is_global_position_ok and h.is_home_position_ok and h.is_armable and h.is_local_position_ok
            home, gps = await tel.home(), await tel.gps_info()
            assert home.latitude_deg == pytest.approx(47.397742) and home.absolute_altitude_m == pytest.approx(488.0)
            assert (gps.num_satellites, int(gps.fix_type.value)) == (10, 3)
            assert await par.get_param_float("MC_ROLLRATE_P") == pytest.approx(0.15)
            await par.set_param_float("MC_ROLLRATE_P", 0.16)
            assert await par.get_param_float("MC_ROLLRATE_P") == pytest.approx(0.16)
            assert await par.get_param_int("COM_OBL_RC_ACT") == 0
            everything = await par.get_all_params()
            assert len(everything.int_params) + len(everything.float_params) == _param_count()
            t0 = time.monotonic()
            with pytest.raises(MissionError) as refused:
                await MissionAsync(system).upload_mission(MissionPlan([MissionItem(47.3978, 8.5456, 5.0, 5.0, True)]))
            assert refused.value.args[0].name == "UNSUPPORTED"  # MissionResult.UNSUPPORTED
            assert time.monotonic() - t0 < 1.0

    try:
        asyncio.run(asyncio.wait_for(run(), 30.0))
    finally:
        _stop(sitl)
