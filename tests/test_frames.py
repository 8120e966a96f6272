"""tiltlink.link.frames: NED/FRD <-> NWU/FLU conversions are involutions and agree with the rotation they encode."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tiltlink.control.quat import from_yaw, rotate_inv, yaw_of
from tiltlink.link import frames

C = np.diag([1.0, -1.0, -1.0])
finite = st.floats(-1e3, 1e3, allow_nan=False)
vec = st.tuples(finite, finite, finite)
quat = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(lambda q: sum(x * x for x in q) > 1e-3)


def _unit(q: tuple[float, ...]) -> tuple[float, float, float, float]:
    n = math.sqrt(sum(x * x for x in q))
    return tuple(x / n for x in q)  # type: ignore[return-value]


def _hamilton_matrix(q: tuple[float, ...]) -> np.ndarray:
    """Body -> earth rotation matrix of a Hamilton quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@given(vec)
def test_vector_round_trips(v: tuple[float, float, float]) -> None:
    assert frames.vec_nwu_to_ned(frames.vec_ned_to_nwu(v)) == v
    assert frames.body_flu_to_frd(frames.body_frd_to_flu(v)) == v
    assert frames.vec_ned_to_nwu(v) == (v[0], -v[1], -v[2])


@given(quat)
def test_quaternion_round_trip(q: tuple[float, float, float, float]) -> None:
    q = _unit(q)
    assert frames.quat_nwu_flu_to_ned_frd(frames.quat_ned_frd_to_nwu_flu(q)) == q


@settings(max_examples=200, deadline=None)
@given(quat, vec)
def test_quaternion_conversion_is_the_frame_change(q: tuple[float, ...], v_body_frd: tuple[float, ...]) -> None:
    """A body FRD vector rotated to NED then expressed in NWU equals the FLU vector rotated by the NWU quat."""
    q = _unit(q)
    q_nwu = frames.quat_ned_frd_to_nwu_flu(q)
    v_ned = _hamilton_matrix(q) @ np.array(v_body_frd)
    v_flu = np.array(frames.body_frd_to_flu(v_body_frd))
    expected_nwu = np.array(frames.vec_ned_to_nwu(tuple(v_ned)))
    assert np.allclose(_hamilton_matrix(q_nwu) @ v_flu, expected_nwu, atol=1e-9 * (1 + np.abs(v_ned).max()))
    # and the core's body -> inertial rotation agrees with the Hamilton matrix in the paper's frames
    assert np.allclose(rotate_inv(q_nwu, tuple(v_flu)), expected_nwu, atol=1e-9 * (1 + np.abs(v_ned).max()))
    assert np.allclose(_hamilton_matrix(q_nwu), C @ _hamilton_matrix(q) @ C)


def test_heading_east_is_yaw_minus_90_degrees() -> None:
    """PX4 yaw +90 deg (nose east, clockwise seen from above) is the paper's yaw -90 deg (east = -y west)."""
    half = math.radians(90.0) / 2
    q_ned_east = (math.cos(half), 0.0, 0.0, math.sin(half))  # rotation about NED down axis
    q_nwu = frames.quat_ned_frd_to_nwu_flu(q_ned_east)
    assert math.isclose(yaw_of(q_nwu), -math.pi / 2, abs_tol=1e-12)
    assert np.allclose(q_nwu, from_yaw(-math.pi / 2), atol=1e-12)


def test_altitude_and_climb_sign() -> None:
    """1 m above home is z_ned = -1 and z_nwu = +1; climbing (vz_ned < 0) is vz_nwu > 0."""
    assert frames.vec_ned_to_nwu((0.0, 0.0, -1.0))[2] == 1.0
    assert frames.vec_ned_to_nwu((0.0, 0.0, -0.5))[2] > 0
    assert frames.vec_ned_to_nwu((0.0, 2.0, 0.0)) == (0.0, -2.0, -0.0)  # 2 m east = -2 m west
