"""What the SITL's simulator reports: the IMU (at rest, in free fall, in tilted hover; seeded noise and bias), the
barometer's standard atmosphere, the HIL frame change and its messages in NED/FRD, decoded controls."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from sitl import hil, sensors
from sitl.autopilot.common import quat_ned, vec_ned
from sitl.config import VehicleParams
from sitl.dynamics import Vehicle
from tests.harness.sitl_vehicles import airborne, hover_thrusts, rot


# -- IMU ----------------------------------------------------------------------------------------------------
def test_imu_at_rest_and_in_free_fall(hb: VehicleParams) -> None:
    acc, gyr = Vehicle(hb).imu()
    np.testing.assert_allclose(acc, [0.0, 0.0, hb.gravity])
    np.testing.assert_allclose(gyr, 0.0)
    veh = airborne(hb, 100.0, w=[0.1, 0.2, 0.3])
    veh.step([0.0] * 4, 0.01)
    acc, gyr = veh.imu()
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)  # free fall: weightless
    np.testing.assert_allclose(gyr, veh.state.w)


def test_imu_in_tilted_hover_reads_thrust_along_body_z(hb: VehicleParams) -> None:
    a = 0.3
    veh = airborne(hb, 100.0, q=[math.cos(a / 2), math.sin(a / 2), 0.0, 0.0])
    u = hover_thrusts(veh)
    veh.step(u, 0.001)
    acc, _ = veh.imu()
    np.testing.assert_allclose(acc, [0.0, 0.0, u.sum() / hb.mass], atol=1e-9)


def test_imu_noise_and_bias_are_seeded_with_the_configured_size(hb: VehicleParams) -> None:
    sim = dataclasses.replace(
        hb.sim, gyro_noise_density=0.01, accel_noise_density=0.1, gyro_bias=(0.01, 0.0, -0.02), seed=3
    )
    p = dataclasses.replace(hb, sim=sim)

    def record(seed: int | None) -> np.ndarray:
        veh = Vehicle(p, seed=seed)
        out = []
        for _ in range(4000):
            veh.step([0.0] * 4, 0.001)
            acc, gyr = veh.imu()
            out.append(np.concatenate([acc, gyr]))
        return np.array(out)

    a, b, c = record(None), record(None), record(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    sigma_g, sigma_a = 0.01 / math.sqrt(0.001), 0.1 / math.sqrt(0.001)
    np.testing.assert_allclose(a[:, 3:].std(axis=0), sigma_g, rtol=0.08)
    np.testing.assert_allclose(a[:, :3].std(axis=0), sigma_a, rtol=0.08)
    np.testing.assert_allclose(a[:, 3:].mean(axis=0), [0.01, 0.0, -0.02], atol=4 * sigma_g / math.sqrt(4000))
    np.testing.assert_allclose(a[:, :3].mean(axis=0), [0.0, 0.0, hb.gravity], atol=4 * sigma_a / math.sqrt(4000))


# -- frames and HIL messages -----------------------------------------------------------------------------
unit = st.floats(-1.0, 1.0, allow_nan=False)


@given(st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 0.01), st.tuples(unit, unit, unit))
@settings(max_examples=60, deadline=None)
def test_hil_frame_change_and_body_rotation(q: tuple[float, ...], v: tuple[float, ...]) -> None:
    qn = np.array(q) / np.linalg.norm(q)
    # against the change of basis built independently (180 deg about x), not the involution restated
    c = Rotation.from_rotvec([math.pi, 0.0, 0.0]).as_matrix()
    np.testing.assert_allclose(rot(quat_ned(qn)), c @ rot(qn) @ c.T, atol=1e-12)
    np.testing.assert_allclose(vec_ned(np.array(v)), c @ np.array(v), atol=1e-12)
    np.testing.assert_allclose(sensors.rotate_to_body(qn, v), rot(qn).T @ np.array(v), atol=1e-12)


def test_baro_is_the_standard_atmosphere() -> None:
    p0, t0 = sensors.baro_from_altitude(0.0)
    assert p0 == pytest.approx(1013.25) and t0 == pytest.approx(15.0)
    assert sensors.baro_from_altitude(1000.0)[0] == pytest.approx(898.75, abs=0.1)


def test_hil_messages_in_ned_frd(hb: VehicleParams) -> None:
    yaw = 0.7  # paper frame: counter-clockwise seen from above, i.e. towards west
    veh = airborne(hb, 10.0, q=[math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], v=[1.0, 2.0, -3.0])
    veh.state = dataclasses.replace(veh.state, w=np.array([0.1, 0.2, 0.3]))
    m = hil.hil_state_msg(veh, 123)
    qw, qx, qy, qz = m.attitude_quaternion
    ned_yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    assert ned_yaw == pytest.approx(-yaw, abs=1e-6)
    assert (m.rollspeed, m.pitchspeed, m.yawspeed) == pytest.approx((0.1, -0.2, -0.3))
    assert (m.vx, m.vy, m.vz) == (100, -200, 300)
    assert m.alt == round((488.0 + 10.0) * 1000) and m.lat == round(47.397742e7)
    assert m.zacc == pytest.approx(hb.gravity * 1000, abs=1)  # falling (rotors off): +g down in FRD
    s = hil.hil_sensor_msg(Vehicle(hb), 0)
    assert (s.xacc, s.yacc, s.zacc) == pytest.approx((0.0, 0.0, -hb.gravity))
    assert s.fields_updated & 0x1FFF == hil.SENSOR_FIELDS
    assert s.zmag > 0.3  # field points down in the northern hemisphere


def test_decode_controls(hb: VehicleParams) -> None:
    c = hil.decode_controls([0.5, float("nan"), 1.5, -0.2] + [0.0] * 12, 129, hb)
    assert c.thrusts == pytest.approx((1.7, 0.0, 3.4, 0.0)) and c.armed
    assert (c.non_finite, c.out_of_range) == (1, 2)
    c = hil.decode_controls([0.5] * 16, 1, hb)
    assert c.thrusts == (0.0,) * 4 and not c.armed
