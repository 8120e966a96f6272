"""End to end: the bridge against both built-in SITL roles, all three output modes, in lockstep.

Each test starts its SITL as a subprocess on a free loopback port; the fixture teardown checks it is really gone
(the sim exits by itself when the bridge disconnects, the autopilot is stopped by our SIGTERM) and its ports free.
Missions are shortened (and run at 250 Hz) to keep the file fast; the tolerances are the behaviour: hover holds,
the 2 m / 135 deg step converges. The bridge flies as ``tiltlink run`` does: the position integral on
(tiltlink/control/position_integral.py) and, against the autopilot role, the SITL's default estimator (PX4's EKF2
errors, sitl/estimator.py); the exceptions fly on ``--estimator ideal`` and say why.
"""

from __future__ import annotations

import os
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tiltlink.bridge import EXIT_HANDSHAKE, Bridge, BridgeError, BridgeOptions
from tiltlink.control.config import load_config
from tiltlink.control.controller import Controller, ControllerOptions
from tiltlink.control.mission import Mission
from tiltlink.control.scenarios import make_scenario
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.factory import make_link

pytestmark = pytest.mark.e2e  # SITL subprocesses and closed-loop flights through the bridge

HUMMINGBIRD = ROOT / "configs" / "hummingbird.toml"
SIH = ROOT / "configs" / "sih_quadx.toml"
RATE = 250.0


@pytest.fixture
def sitl() -> Iterator[Any]:
    """``start(output, config) -> url``; at teardown every SITL is checked to be really gone (see
    :func:`_check_gone`) and its ports free."""
    procs: list[tuple[SitlProcess, str, list[int]]] = []

    def start(output: str, config: Path, profile: str | None = None, estimator: str = "px4") -> str:
        if output == "motors":
            p = SitlProcess(["sim", "--config", str(config), "--port", "0", "--rate", f"{RATE:g}", "--max-wall", "60"])
            port = p.wait_ready()
            procs.append((p, "sim", [port]))
            return f"tcp:127.0.0.1:{port}"
        peer = free_udp_port()
        profile = profile or ("px4-1.13" if output == "torque-thrust" else "px4-1.14")
        argv = ["autopilot", "--config", str(config), "--profile", profile, "--port", "0"]
        argv += ["--peer", f"127.0.0.1:{peer}", "--rate", f"{RATE:g}", "--lockstep", "--estimator", estimator]
        p = SitlProcess(argv)
        procs.append((p, "autopilot", [p.wait_ready(), peer]))  # its own port and the bridge's udpin port
        return f"udpin:127.0.0.1:{peer}"

    yield start
    for p, role, ports in procs:
        if role == "sim":
            _sim_ends_when_its_client_leaves(p)
        else:
            _autopilot_stops_on_our_sigterm(p)
        _check_gone(p, role, ports)


def _sim_ends_when_its_client_leaves(p: SitlProcess) -> None:
    """``sitl sim`` serves one client and exits 0 when it disconnects (sitl/sim.py: "0 normal end (client
    gone ...)"): the bridge closing its link ends it without any signal from us."""
    try:
        rc = p.proc.wait(5.0)
    except subprocess.TimeoutExpired:
        p.stop()
        pytest.fail(f"sitl sim still running 5 s after the bridge finished (link not closed?):\n{p.lines[-5:]}")
    assert rc == 0, p.lines[-5:]
    assert any("session end" in line for line in p.lines), p.lines[-5:]


def _autopilot_stops_on_our_sigterm(p: SitlProcess) -> None:
    """``sitl autopilot`` runs until stopped (no --max-wall / --max-sim-time here), catches SIGTERM and exits 0
    (sitl/autopilot.py): still running before our SIGTERM, and 0 after it, means our signal stopped it. The
    default action would give -SIGTERM, and SitlProcess.stop's SIGKILL fallback (after 3 s) -SIGKILL."""
    assert p.proc.poll() is None, f"the autopilot exited before teardown: rc {p.proc.returncode}, {p.lines[-5:]}"
    t0 = time.monotonic()
    rc = p.stop()
    assert rc == 0, (rc, p.lines[-5:])
    assert time.monotonic() - t0 < 2.0  # handled promptly, not left for the SIGKILL fallback


def _check_gone(p: SitlProcess, role: str, ports: list[int]) -> None:
    pid = p.proc.pid
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)  # reaped: no such process
    with pytest.raises(ProcessLookupError):
        os.killpg(pid, 0)  # and nothing left in its process group (it runs in its own session)
    assert not Path(f"/proc/{pid}").exists()
    if role == "sim":
        with pytest.raises(ConnectionRefusedError), socket.create_connection(("127.0.0.1", ports[0]), timeout=1.0):
            pass  # nobody listening on the TCP port any more
    else:
        for port in ports:  # both UDP ports can be bound again: nobody (SITL or bridge) holds them
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", port))


def _fly(
    url: str, output: str, config: Path, scenario: str, telemetry_rate: float | None = None, **scenario_opts: float
) -> Any:
    cfg = load_config(config)
    opts = BridgeOptions(
        output=output, connect=url, rate=RATE, lockstep=True, heartbeat_timeout=10.0, telemetry_rate=telemetry_rate
    )
    mission = Mission(make_scenario(scenario, **scenario_opts), takeoff=1.5, settle=0.5, land=1.5)
    ctrl = Controller(cfg, ControllerOptions(position_integral=True))  # the flight default of `tiltlink run`
    bridge = Bridge(opts, lambda: make_link(opts, cfg.geometry), ctrl, mission, say=lambda s: None)
    stats = bridge.run()
    return bridge, stats


def _assert_hover_holds(stats: Any) -> None:
    assert stats.control_cycles > 0.9 * RATE * 1.5
    assert stats.final_pos_err < 0.03, stats.summary()
    assert stats.max_red_deg < 3.0, stats.summary()
    assert abs(stats.final_yaw_deg) < 1.0


def _assert_step_converges(stats: Any, tilt_tol_deg: float = 3.0, yaw_tol_deg: float = 3.0) -> None:
    s = stats.summary()
    assert stats.max_red_deg > 20.0, s  # it did fly the manoeuvre (tilted hard towards +x)
    assert stats.max_yaw_deg > 120.0, s  # and saw the 135 deg yaw step
    assert stats.final_pos_err < 0.1, s  # converged to the new set point
    assert abs(stats.final_yaw_deg) < yaw_tol_deg and stats.final_red_deg < tilt_tol_deg, s


@pytest.mark.parametrize("output", ["motors", "rates", "torque-thrust"])
def test_hover_holds(sitl: Any, output: str) -> None:
    """3 cm and 3 deg after a 1.5 s hover are bounds for a known state, so the autopilot role reports the truth
    (``--estimator ideal``): with PX4's erring estimate the reported position is off by its bias (about
    1.2 s x 0.2 m/s, no controller can see it) and the estimate's noise alone puts 3.7 deg (torque-thrust) and
    6.2 deg (rates) into the reduced-attitude error, with 3.3-3.4 cm left in the estimate's frame after 1.5 s
    (the integral's T_i = 1 s has not finished). The step tests below fly on the estimate."""
    url = sitl(output, HUMMINGBIRD, estimator="ideal")
    bridge, stats = _fly(url, output, HUMMINGBIRD, "hover", duration=1.5)
    _assert_hover_holds(stats)
    assert bridge.link.ignored == 0


@pytest.mark.parametrize("output", ["motors", "rates", "torque-thrust"])
def test_step_converges(sitl: Any, output: str) -> None:
    url = sitl(output, HUMMINGBIRD)
    # rates: the autopilot's own rate PID (PX4's SIH gains scaled to this vehicle, about 6x weaker than the law's
    # K_d: issue 13) and allocation settle the tilt and the yaw more slowly (measured: yaw 26 deg off at 4 s,
    # 3.5 deg at 7 s, 1.8 deg at 8 s)
    _, stats = _fly(url, output, HUMMINGBIRD, "step", duration=8.0 if output == "rates" else 4.0)
    rates = output == "rates"  # final yaw 1.8-3.8 deg over repeated runs (the autopilot's clock is wall-paced)
    _assert_step_converges(stats, tilt_tol_deg=8.0 if rates else 3.0, yaw_tol_deg=5.0 if rates else 3.0)


def test_motors_follow_hil_sensor_steps_when_ground_truth_is_slower(sitl: Any) -> None:
    """A simulator sending HIL_STATE_QUATERNION every 4th step (as asked) still gets one setpoint per step:
    HIL_SENSOR is the lockstep tick, as for PX4; the state is at most 3 steps old."""
    url = sitl("motors", HUMMINGBIRD)
    bridge, stats = _fly(url, "motors", HUMMINGBIRD, "hover", telemetry_rate=RATE / 4, duration=1.5)
    _assert_hover_holds(stats)
    rates = bridge.tel.flight_rates()
    assert rates["attitude"] == pytest.approx(RATE / 4, rel=0.05)  # ground truth at the requested rate
    assert stats.flight_time * RATE * 0.98 < stats.cycles  # ... and still a setpoint for every step


def test_step_converges_on_the_x_vehicle_with_rotor_lag(sitl: Any) -> None:
    url = sitl("rates", SIH)
    _, stats = _fly(url, "rates", SIH, "step", duration=5.0)
    _assert_step_converges(stats)


def test_torque_thrust_against_px4_1_14_is_refused_clearly(sitl: Any) -> None:
    """v1.14 ignores SET_ACTUATOR_CONTROL_TARGET: no proof of life, so OFFBOARD/arming is refused."""
    url = sitl("torque-thrust", HUMMINGBIRD, profile="px4-1.14")
    with pytest.raises(BridgeError) as info:
        _fly(url, "torque-thrust", HUMMINGBIRD, "hover", duration=1.0)
    assert info.value.code == EXIT_HANDSHAKE
    assert "refused" in str(info.value)
