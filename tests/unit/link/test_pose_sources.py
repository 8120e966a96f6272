"""The vehicle state's sources over PX4's uORB bridges: body rates differenced from attitude samples
(tiltlink.link.attitude_rates, checked against rotations known in closed form) and the choice of PX4's pose topics
(tiltlink.link.uorb_sources)."""

from __future__ import annotations

import math

import pytest

from tiltlink.link.attitude_rates import DifferencedRates, rates_between
from tiltlink.link.uorb_sources import DIFFERENCED, MIN_EVIDENCE, SourceWatch, choose_sources, silent_topics
from tiltlink.link.uorb_telemetry import UorbTelemetry
from tiltlink.wire.frames import Quat, Vec3
from tiltlink.wire.uorb import layout

ODO, ATT, AV, LP = (f"/fmu/out/{n}" for n in ("vehicle_odometry", "vehicle_attitude", "vehicle_angular_velocity",
                                                "vehicle_local_position"))  # fmt: skip


def _hamilton(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)  # fmt: skip


def _spin(q0: Quat, w: Vec3, t: float) -> Quat:
    """q0 turned at constant body rates w [rad/s] for t [s]: q0 * exp(w t / 2)."""
    n = math.sqrt(sum(x * x for x in w))
    half = 0.5 * n * t
    s = math.sin(half) / n
    return _hamilton(q0, (math.cos(half), w[0] * s, w[1] * s, w[2] * s))


Q0 = (math.cos(0.4), math.sin(0.4) * 0.6, 0.0, math.sin(0.4) * 0.8)  # some tilted, yawed attitude
W = (1.5, -0.7, 2.5)  # [rad/s] body


@pytest.mark.parametrize("dt", [0.004, 0.0041, 0.02, 0.3])
def test_the_difference_of_a_constant_rotation_is_its_rate(dt: float) -> None:
    assert rates_between(_spin(Q0, W, 1.0), _spin(Q0, W, 1.0 + dt), dt) == pytest.approx(W, rel=1e-9)


def test_the_sign_of_a_quaternion_does_not_matter_and_rest_is_zero() -> None:
    q1 = _spin(Q0, W, 0.01)
    assert rates_between(Q0, tuple(-x for x in q1), 0.01) == pytest.approx(W, rel=1e-9)  # type: ignore[arg-type]
    assert rates_between(Q0, Q0, 0.01) == (0.0, 0.0, 0.0)


def test_the_filter_passes_a_constant_rate_and_lags_a_step_by_its_time_constant() -> None:
    f = DifferencedRates(cutoff_hz=40.0)
    dt = 1.0 / 244.0
    assert f.update(0.0, Q0) is None  # one sample: no difference yet
    q, t = Q0, 0.0
    for _ in range(50):
        t += dt
        q = _spin(q, W, dt)
        out = f.update(t, q)
    assert out == pytest.approx(W, rel=1e-9)
    t_step = t
    tau = 1.0 / (2.0 * math.pi * 40.0)
    while t < t_step + tau - 1e-9:  # the rotation stops: after a time constant 1/e of the rate is left
        t += dt
        out = f.update(t, q)
    assert out is not None
    left = out[2] / W[2]
    assert math.exp(-(t - t_step) / tau) == pytest.approx(left, rel=1e-6)


def test_a_gap_or_an_estimator_reset_starts_again_instead_of_a_spike() -> None:
    f = DifferencedRates(max_gap=0.05)
    f.update(0.0, Q0)
    assert f.update(0.004, _spin(Q0, W, 0.004)) is not None
    assert f.update(0.2, _spin(Q0, W, 0.2)) is None  # 196 ms gap
    assert f.update(0.204, _spin(Q0, W, 0.204)) == pytest.approx(W, rel=1e-9)
    yawed = _hamilton((math.cos(0.5), 0.0, 0.0, math.sin(0.5)), _spin(Q0, W, 0.208))
    assert f.update(0.208, yawed, reset_counter=1) is None  # the estimator jumped its yaw: not a rotation
    assert f.update(0.204, Q0, reset_counter=1) is None  # older sample: nothing new


def test_sources_by_priority_and_silent_topics_named() -> None:
    everything = choose_sources({ODO, ATT, AV, LP})
    assert (
        everything.line()
        == "attitude: vehicle_attitude, rates: vehicle_angular_velocity, position: vehicle_local_position"
    )
    no_odometry = choose_sources({ATT, LP})
    assert no_odometry.rates == DIFFERENCED and no_odometry.position == "vehicle_local_position"
    assert (
        choose_sources({ODO}).line()
        == "attitude: vehicle_odometry, rates: vehicle_odometry, position: vehicle_odometry"
    )
    assert not choose_sources({AV}).complete
    assert silent_topics([ODO, ATT, LP, "/fmu/out/vehicle_status"], {ATT, LP}) == [ODO]


def test_a_topic_is_silent_only_once_another_has_sent_enough() -> None:
    """A lockstep vehicle sends one burst, then waits to be streamed to: one sample each is no verdict; once
    vehicle_attitude has sent MIN_EVIDENCE samples and vehicle_odometry none, odometry is silent."""
    watch = SourceWatch([ODO, ATT, LP, "/fmu/out/vehicle_status"], angular_velocity_offered=False)
    assert not watch.judge({ATT: 1, LP: 1}) and watch.sources is None and watch.warnings(0.0) == []
    assert watch.judge({ATT: MIN_EVIDENCE, LP: 12})
    assert watch.silent == [ODO] and watch.sources is not None and watch.sources.rates == DIFFERENCED
    warnings = watch.warnings(0.0)
    assert ODO in warnings[0] and "sent no sample" in warnings[0] and "differenced" in warnings[1]
    every = SourceWatch([ODO, ATT, LP], angular_velocity_offered=False)
    assert every.judge({ODO: 1, ATT: 1, LP: 1}) and every.silent == []  # all sent: decided at once
    assert "vehicle_angular_velocity" in every.warnings(122.0)[0]


def _attitude(t: float, q: Quat, reset: int = 0) -> tuple:
    us = round(t * 1e6)
    return layout("VehicleAttitude", "main").unpack_body(
        layout("VehicleAttitude", "main").pack_body(us, us, *q, 0.0, 0.0, 0.0, 0.0, reset)
    )


def test_without_rate_topics_the_state_flies_with_differenced_rates_then_takes_measured_ones() -> None:
    """PX4 with a silent vehicle_odometry and no vehicle_angular_velocity: the state's rates are the differenced
    ones (FRD in, FLU in the state); once vehicle_angular_velocity sends, its rates are the ones kept."""
    tel = UorbTelemetry()
    dt = 1.0 / 244.0
    q = Q0
    for k in range(40):
        q = _spin(q, W, dt)
        tel.attitude_sample(_attitude(1.0 + k * dt, q), now=float(k))
    assert tel.n_differenced >= 38
    assert tel.w == pytest.approx((W[0], -W[1], -W[2]), rel=1e-3)  # float32 q, stamps in us
    t = 1.0 + 40 * dt
    measured = (0.1, 0.2, 0.3)
    tel.angular_velocity((0, round(t * 1e6), *measured, 0.0, 0.0, 0.0), now=40.0)
    q = _spin(q, W, dt)
    n = tel.n_differenced
    tel.attitude_sample(_attitude(t + 0.001, q), now=40.0)
    assert tel.n_differenced == n and tel.w == pytest.approx((0.1, -0.2, -0.3), rel=1e-6)


@pytest.mark.parametrize("px4", ["v1.14", "v1.15", "v1.16", "v1.17", "main"])
def test_local_position_is_read_by_field_name_in_every_px4_layout(px4: str) -> None:
    """vehicle_local_position is read by index, not as a dict: the indexes come from each version's layout, and
    an invalid or older sample is not taken."""
    from tiltlink.wire.cdr import CDR_LE_HEADER

    lp = layout("VehicleLocalPosition", px4)
    ok = {"xy_valid": True, "z_valid": True, "v_xy_valid": True, "v_z_valid": True}
    values = {"timestamp_sample": 2_000_000, "x": 1.5, "y": -2.5, "z": -3.5, "vx": 0.25, "vy": -0.5, "vz": 0.75}
    tel = UorbTelemetry(max_age=10.0)
    assert tel.take(LP, lp, CDR_LE_HEADER + lp.encode_body({**values, **ok}), 2.0, 1, offset=4)
    assert (tel.p, tel.v, tel.t_pos) == ((1.5, 2.5, 3.5), (0.25, 0.5, -0.75), 2.0)  # NED in, NWU inside
    for bad in ({"z_valid": False}, {"timestamp_sample": 1_000_000}):
        tel.take(LP, lp, CDR_LE_HEADER + lp.encode_body({**values, **ok, **bad, "x": 9.0}), 2.1, 1, offset=4)
        assert tel.p[0] == 1.5
