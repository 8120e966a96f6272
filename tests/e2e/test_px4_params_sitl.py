"""End to end (issue 13): ``rates`` against the SITL's PX4 role (``python -m sitl autopilot --config
configs/sih_quadx.toml``, lockstep), which answers PX4's parameter protocol and applies PARAM_SET to its rate loop
at once.

- ``--px4-rate-gains match`` flies the step with the SITL's rate loop at K_d: the yaw response is the in-process
  law (21)'s, far closer than ``keep``'s; afterwards the SITL's parameters are PX4's again;
- the originals are restored after SIGTERM and Ctrl-C mid-flight and after a refused arm;
- a config whose rotor order disagrees with the SITL's CA_ROTOR* is refused in one line, exit 2, before arming.
"""

from __future__ import annotations

import json
import signal
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.harness.paths import ROOT
from tests.harness.procs import PYTHON, Proc
from tiltlink.control.scenarios import Step
from tiltlink.experiments.common import load
from tiltlink.experiments.rate_gains import fly_through_sitl, in_process
from tiltlink.experiments.sitl_process import SitlProcess, free_udp_port
from tiltlink.link.mavlink.inbox import Connection
from tiltlink.link.mavlink.params import ParamClient
from tiltlink.log.read import read_log
from tiltlink.px4.params_file import read_params_file
from tiltlink.px4.vehicle import LOOP_PARAMS

pytestmark = pytest.mark.e2e

SIH = ROOT / "configs" / "sih_quadx.toml"
#: PX4's SIH airframe values as read from PX4 SITL, and as the built-in SITL reports them
SIH_RATE_LOOP = {"MC_ROLLRATE_P": 0.15, "MC_ROLLRATE_I": 0.2, "MC_ROLLRATE_D": 0.003, "MC_YAWRATE_P": 0.2,
                 "MC_YAWRATE_I": 0.1, "MC_YAWRATE_K": 1.0, "MC_YAW_TQ_CUTOFF": 2.0}  # fmt: skip


def _read_params(peer: int, names: tuple[str, ...] = LOOP_PARAMS) -> dict[str, float | int]:
    """The SITL's values, read on the bridge's port once the bridge has let it go."""
    conn = Connection.to(f"udpin:127.0.0.1:{peer}", target_system=1)
    conn.open()
    try:
        conn.wait_heartbeat(5.0)
        client = ParamClient(conn)
        return {n: client.get(n) for n in names}
    finally:
        conn.close()


def _assert_px4s_own(values: dict[str, float | int]) -> None:
    for name, want in SIH_RATE_LOOP.items():
        assert values[name] == pytest.approx(want, rel=1e-6), (name, values[name])


@pytest.fixture
def autopilot() -> Iterator[Callable[..., int]]:
    """``start(profile="px4-1.14") -> peer port``: the SITL autopilot (SIH quad-x, lockstep, 250 Hz), stopped by
    PID at teardown."""
    procs: list[SitlProcess] = []

    def start(profile: str = "px4-1.14") -> int:
        peer = free_udp_port()
        p = SitlProcess(["autopilot", "--config", str(SIH), "--profile", profile, "--port", "0",
                         "--peer", f"127.0.0.1:{peer}", "--rate", "250", "--lockstep"])  # fmt: skip
        procs.append(p)
        p.wait_ready()
        return peer

    try:
        yield start
    finally:
        for p in procs:
            p.stop()


def test_match_flies_the_step_as_the_in_process_law_and_restores_px4s_values(autopilot: Any) -> None:
    step = Step(duration=4.0)
    cfg, params = load(SIH)
    ref = in_process(cfg, params, step)
    peer = autopilot()
    keep, _ = fly_through_sitl(SIH, "keep", step, port=peer)
    _assert_px4s_own(_read_params(peer))  # keep changes nothing
    match, bridge = fly_through_sitl(SIH, "match", step, port=free_udp_port())
    assert bridge.params.restored
    d_match = abs(match["t_yaw_5deg_s"] - ref["t_yaw_5deg_s"])
    d_keep = abs(keep["t_yaw_5deg_s"] - ref["t_yaw_5deg_s"])
    # measured: in-process 2.22 s / 0 deg; match 2.21 s / 0 deg; keep 1.48 s / 8.7 deg overshoot
    assert d_match < 0.15 and abs(match["yaw_overshoot_deg"] - ref["yaw_overshoot_deg"]) < 2.0, (match, ref)
    assert d_keep > 3 * d_match and keep["yaw_overshoot_deg"] > ref["yaw_overshoot_deg"] + 4.0, (keep, ref)
    assert abs(match["max_reduced_err_deg"] - ref["max_reduced_err_deg"]) < 3.0


def _run(spawn: Callable[..., Proc], peer: int, tmp_path: Path, *extra: str) -> tuple[Proc, Path]:
    log = tmp_path / "run.mcap"
    p = spawn([PYTHON, "-m", "tiltlink.app.cli", "run", "--output", "rates", "--config", str(SIH),
               "--connect", f"udpin:127.0.0.1:{peer}", "--lockstep", "--rate", "250", "--scenario", "step",
               "--record", str(log), "--takeoff", "1.5", *extra])  # fmt: skip
    return p, tmp_path / "run-px4-params.json"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_mid_flight_lands_and_restores(
    autopilot: Any, spawn: Callable[..., Proc], tmp_path: Path, signum: int
) -> None:
    peer = autopilot()
    p, saved = _run(spawn, peer, tmp_path, "--px4-rate-gains", "match")
    p.wait_for(r"armed; flying", timeout=30.0)
    _assert_px4s_own(read_params_file(str(saved)))  # the originals reached the file before any PARAM_SET
    p.signal(signum)
    assert p.wait(30.0) == 130, p.stderr
    assert "PX4's rate-loop parameters restored (16 values)" in p.stderr
    _assert_px4s_own(_read_params(peer))
    meta = read_log(tmp_path / "run.mcap").metadata["tiltlink.px4"]  # the log has them too, with the units
    _assert_px4s_own(json.loads(meta["originals"]))
    assert json.loads(meta["units"])["yaw"] == pytest.approx(0.4)


def test_a_refused_arm_restores(autopilot: Any, spawn: Callable[..., Proc], tmp_path: Path) -> None:
    """torque-thrust against PX4 v1.14: SET_ACTUATOR_CONTROL_TARGET is ignored, so OFFBOARD/arming is refused
    after the rate loop was matched."""
    peer = autopilot()
    log = tmp_path / "run.mcap"
    p = spawn([PYTHON, "-m", "tiltlink.app.cli", "run", "--output", "torque-thrust", "--config", str(SIH),
               "--connect", f"udpin:127.0.0.1:{peer}", "--lockstep", "--rate", "250", "--record", str(log),
               "--px4-rate-gains", "match"])  # fmt: skip
    assert p.wait(60.0) == 5, p.stderr
    assert "set to the law's K_d" in p.stderr and "restored (16 values)" in p.stderr
    _assert_px4s_own(_read_params(peer))


def test_a_config_with_another_rotor_order_is_refused_in_one_line(
    autopilot: Any, spawn: Callable[..., Proc], tmp_path: Path
) -> None:
    text = SIH.read_text()
    swapped = text.replace('layout = "x"', 'layout = "custom"\npositions = [[0.2, 0.2], [-0.2, -0.2], [0.2, -0.2], '
                           '[-0.2, 0.2]]\nspin = ["cw", "cw", "ccw", "ccw"]', 1)  # fmt: skip
    assert swapped != text
    bad = tmp_path / "swapped.toml"
    bad.write_text(swapped)
    peer = autopilot()
    p = spawn([PYTHON, "-m", "tiltlink.app.cli", "run", "--output", "rates", "--config", str(bad),
               "--connect", f"udpin:127.0.0.1:{peer}", "--lockstep", "--no-record",
               "--px4-rate-gains", "match"])  # fmt: skip
    assert p.wait(30.0) == 2, p.stderr
    errors = [line for line in p.stderr.splitlines() if "error:" in line]
    assert errors == [
        "tiltlink: error: config against the vehicle: rotor 0 disagrees: config FRD (+0.200, -0.200) m cw, PX4 "
        "CA_ROTOR0 PX +0.2 PY +0.2 KM +0.05 (ccw); a wrong motor order or spin direction crashes: fix the config's "
        "[rotors] or PX4's CA_ROTOR*"
    ], p.stderr
    assert "arming" not in p.stderr and "set to the law's K_d" not in p.stderr
    _assert_px4s_own(_read_params(peer))
