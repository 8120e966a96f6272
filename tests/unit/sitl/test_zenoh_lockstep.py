"""The SITL's Zenoh role in lockstep, in process: the handshake between a step's telemetry and the set point
that answers it (sitl.uorb.autopilot's module docstring). Over a real router it is flown in
tests/e2e/test_bridge_zenoh_sitl.py and tests/e2e/test_sitl_zenoh_raw_client.py."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sitl.autopilot.config import AutopilotConfig
from sitl.autopilot.server import build_parser
from sitl.config import load_vehicle
from sitl.uorb.autopilot import is_repeat
from sitl.zenoh.bridge import Role
from tests.harness.paths import ROOT
from tiltlink.wire.zenoh_names import ZENOH_TOPICS as TOPICS

SIH = load_vehicle(ROOT / "configs" / "sih_quadx.toml")
POSE = ("/fmu/out/vehicle_odometry", "/fmu/out/vehicle_attitude", "/fmu/out/vehicle_angular_velocity")
PERIOD_US = 4000  # --rate 250


def _role(angular_velocity: bool = True) -> tuple[Role, list[tuple[str, dict[str, Any]]]]:
    """The role as ``--link zenoh --lockstep`` builds it (its session never opened), and what it publishes."""
    argv = ["--link", "zenoh", "--connect", "tcp/127.0.0.1:7447", "--rate", "250", "--lockstep",
            "--estimator", "ideal"] + (["--angular-velocity"] if angular_velocity else [])  # fmt: skip
    args = build_parser().parse_args(argv)
    role = Role(args, SIH, AutopilotConfig())
    out: list[tuple[str, dict[str, Any]]] = []
    role.session.put = lambda topic, payload, time_us: out.append((topic.name, topic.layout.decode(payload)))
    return role, out


def _sample(name: str, **fields: Any) -> tuple[str, bytes]:
    topic = TOPICS[name]
    return topic.key(0), topic.layout.encode(fields)


def _motors(stamp_us: int, c: float = 0.0) -> tuple[str, bytes]:
    return _sample("/fmu/in/actuator_motors", timestamp=stamp_us, timestamp_sample=stamp_us,
                   control=[c] * 4 + [math.nan] * 8)  # fmt: skip


def _t_us(role: Role) -> int:
    return round(role.core.t * 1e6)


def test_each_steps_telemetry_is_stamped_with_the_step_and_starts_with_the_odometry() -> None:
    """A pose sample stamped between steps (a physics substep's time) or ahead of its step's odometry makes a
    client that steps on its telemetry's clock answer one step twice (the SITL then runs ahead of its set points)."""
    role, out = _role()
    for _ in range(300):  # vehicle_attitude's 244 Hz slides through every phase of the 250 Hz steps
        out.clear()
        role.drain(_motors(_t_us(role)), tick=True)
        pose = [(name, f["timestamp_sample"]) for name, f in out if name in POSE]
        assert pose and pose[0][0] == "/fmu/out/vehicle_odometry", pose
        assert {stamp for _, stamp in pose} == {_t_us(role)}, pose


def test_a_set_point_steps_the_clock_once_and_a_repeat_resends_the_step() -> None:
    role, out = _role()
    for _ in range(3):
        role.drain(_motors(_t_us(role)), tick=True)
    assert _t_us(role) == 3 * PERIOD_US
    out.clear()
    role.drain(_motors(2 * PERIOD_US, 0.1), tick=True)  # answers step 2 again: the bridge's resend after a wait
    assert _t_us(role) == 3 * PERIOD_US
    assert [(n, f["timestamp_sample"]) for n, f in out if n in POSE] == [
        ("/fmu/out/vehicle_odometry", 3 * PERIOD_US),
        ("/fmu/out/vehicle_angular_velocity", 3 * PERIOD_US),
    ]  # the step's state again, for a client that lost it
    assert role.core.sp_motors[:4] == [float(np.float32(0.1))] * 4  # the repeat's values stand until the next answer
    role.drain(_motors(3 * PERIOD_US - 1), tick=True)  # the client's rounding: still the current step
    assert _t_us(role) == 4 * PERIOD_US


def test_answers_already_in_flight_collapse_to_one_per_step() -> None:
    """Set points that answer steps 1..3 while the SITL is at step 3 (e.g. a client's start-up set points each
    stepped the clock): only the one for step 3 steps it, so one set point is in flight again."""
    role, _ = _role()
    for _ in range(3):
        role.drain(_motors(0), tick=True)  # unstamped: steps every time, as before
    assert _t_us(role) == 3 * PERIOD_US
    role.drain(_motors(1 * PERIOD_US), tick=True)
    role.drain(_motors(2 * PERIOD_US), tick=True)
    assert _t_us(role) == 3 * PERIOD_US
    role.drain(_motors(3 * PERIOD_US), tick=True)
    assert _t_us(role) == 4 * PERIOD_US


def test_rates_and_torque_set_points_answer_by_their_stamps() -> None:
    role, _ = _role()
    rates = {"roll": 0.0, "pitch": 0.0, "yaw": 0.0, "thrust_body": (0.0, 0.0, -0.1)}
    role.drain(_sample("/fmu/in/vehicle_rates_setpoint", timestamp=0, **rates), tick=True)
    role.drain(_sample("/fmu/in/vehicle_rates_setpoint", timestamp=PERIOD_US, **rates), tick=True)
    role.drain(_sample("/fmu/in/vehicle_rates_setpoint", timestamp=PERIOD_US, **rates), tick=True)  # a repeat
    assert _t_us(role) == 2 * PERIOD_US
    thrust = _sample("/fmu/in/vehicle_thrust_setpoint", timestamp_sample=2 * PERIOD_US, xyz=(0.0, 0.0, -0.1))
    torque = _sample("/fmu/in/vehicle_torque_setpoint", timestamp_sample=2 * PERIOD_US, xyz=(0.0, 0.0, 0.0))
    role.drain(thrust, tick=True)  # not a set point message: no step
    role.drain(torque, tick=True)
    role.drain(torque, tick=True)
    assert _t_us(role) == 3 * PERIOD_US


def test_repeat_rule() -> None:
    assert not is_repeat(0, 1.0, 0.004)  # unstamped
    assert not is_repeat(1_000_000, 1.0, 0.004) and not is_repeat(998_001, 1.0, 0.004)
    assert is_repeat(996_000, 1.0, 0.004) and is_repeat(1, 1.0, 0.004)
    assert not is_repeat(1_004_000, 1.0, 0.004)  # ahead of the step (another clock): answers it
