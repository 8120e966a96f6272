"""tiltlink.wire.frames against independent references (scipy's rotations, physically known attitudes).

The change of basis NED -> NWU (and FRD -> FLU) is built here, not taken from the module: a 180 deg rotation
about x, ``C = Rotation.from_rotvec([pi, 0, 0])``. Every conversion must agree with it: vectors are ``C v``, and
an attitude (body -> earth rotation ``R``) becomes ``C R C^T``. scipy quaternions are scalar-last (x, y, z, w);
PX4's and the paper's are scalar-first (w, x, y, z), and both are Hamilton body -> earth (paper-notes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tiltlink.control import quat as pq
from tiltlink.wire import frames

C_ROT = Rotation.from_rotvec([math.pi, 0.0, 0.0])  # NED -> NWU and FRD -> FLU, built independently
C = C_ROT.as_matrix()

finite = st.floats(-1e3, 1e3, allow_nan=False)
vec = st.tuples(finite, finite, finite)
unit = st.floats(-1, 1, allow_nan=False)
quats = st.tuples(unit, unit, unit, unit).filter(lambda q: sum(x * x for x in q) > 1e-3)


def _unit(q: tuple[float, ...]) -> tuple[float, float, float, float]:
    n = math.sqrt(sum(x * x for x in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _rot(q_wxyz: tuple[float, ...]) -> Rotation:
    """scipy Rotation (body -> earth) of a scalar-first Hamilton quaternion."""
    w, x, y, z = q_wxyz
    return Rotation.from_quat([x, y, z, w])


def _wxyz(r: Rotation) -> tuple[float, float, float, float]:
    x, y, z, w = r.as_quat()
    return (float(w), float(x), float(y), float(z))


def _same_rotation(a: tuple[float, ...], b: tuple[float, ...], atol: float = 1e-12) -> bool:
    """Equal as rotations: q and -q are the same attitude."""
    return bool(np.allclose(a, b, atol=atol) or np.allclose(a, [-x for x in b], atol=atol))


def _tol(*vs: object) -> float:
    return 1e-9 * (1.0 + max(float(np.abs(np.asarray(v)).max()) for v in vs))


# --- vectors ----------------------------------------------------------------------------------------------
@given(vec)
def test_vectors_are_the_180_degree_rotation_about_x(v: tuple[float, float, float]) -> None:
    want = C @ np.array(v)
    for f in (frames.vec_ned_to_nwu, frames.vec_nwu_to_ned, frames.body_frd_to_flu, frames.body_flu_to_frd):
        np.testing.assert_allclose(f(v), want, atol=_tol(v))
    # and the inverse direction is C^T (here C^T == C, but it is checked against C^T, not assumed)
    np.testing.assert_allclose(frames.vec_nwu_to_ned(tuple(want)), C.T @ want, atol=_tol(v))


@given(vec, vec)
def test_vector_conversion_keeps_handedness(a: tuple[float, float, float], b: tuple[float, float, float]) -> None:
    """A proper rotation (det +1): converting a cross product equals the cross product of converted vectors.
    A mirror (flipping one axis, or all three) would fail this."""
    lhs = frames.vec_ned_to_nwu(tuple(np.cross(a, b)))
    rhs = np.cross(frames.vec_ned_to_nwu(a), frames.vec_ned_to_nwu(b))
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * (1 + np.abs(a).max() * np.abs(b).max()))
    assert np.linalg.det(C) == pytest.approx(1.0)


def test_known_earth_vectors() -> None:
    """1 m above home, gravity, 2 m east, climbing: each written down in both frames by hand."""
    assert frames.vec_ned_to_nwu((0.0, 0.0, -1.0)) == (0.0, 0.0, 1.0)  # 1 m up
    assert frames.vec_ned_to_nwu((0.0, 0.0, 9.81)) == (0.0, 0.0, -9.81)  # gravity points down: -z in NWU
    assert frames.vec_ned_to_nwu((0.0, 2.0, 0.0)) == (0.0, -2.0, 0.0)  # 2 m east is -2 m west
    assert frames.vec_ned_to_nwu((3.0, 0.0, 0.0)) == (3.0, 0.0, 0.0)  # north is north
    assert frames.vec_nwu_to_ned((0.0, 0.0, 0.5)) == (0.0, 0.0, -0.5)  # climbing 0.5 m/s: vz_ned < 0


def test_thrust_up_in_flu_is_minus_z_in_frd() -> None:
    """The paper's thrust along body +z (up, FLU) is PX4's thrust along body -z (FRD)."""
    f = 5.13
    assert frames.body_flu_to_frd((0.0, 0.0, f)) == (0.0, 0.0, -f)
    assert frames.body_frd_to_flu((0.0, 0.0, -f)) == (0.0, 0.0, f)
    # a right-wing-down roll torque (+x FRD) is a +x roll torque in FLU too; a nose-up pitch torque is +y in FRD
    # (about the right wing) and -y in FLU (about the left wing)
    assert frames.body_frd_to_flu((0.1, 0.2, 0.0)) == (0.1, -0.2, 0.0)


# --- attitudes --------------------------------------------------------------------------------------------
@settings(deadline=None)
@given(quats)
def test_quaternion_conversion_is_conjugation_by_c(q: tuple[float, ...]) -> None:
    """R_nwu(q') = C R_ned(q) C^T, with R the body -> earth matrix computed by scipy."""
    q = _unit(q)
    q_nwu = frames.quat_ned_frd_to_nwu_flu(q)
    np.testing.assert_allclose(_rot(q_nwu).as_matrix(), C @ _rot(q).as_matrix() @ C.T, atol=1e-12)
    assert _same_rotation(q_nwu, _wxyz(C_ROT * _rot(q) * C_ROT.inv()))
    assert pq.norm(q_nwu) == pytest.approx(1.0, abs=1e-12)
    # the reverse direction is conjugation by C^T
    back = frames.quat_nwu_flu_to_ned_frd(q_nwu)
    np.testing.assert_allclose(_rot(back).as_matrix(), C.T @ _rot(q_nwu).as_matrix() @ C, atol=1e-12)


@settings(deadline=None)
@given(quats, vec)
def test_rotate_then_convert_equals_convert_then_rotate(q: tuple[float, ...], v_frd: tuple[float, ...]) -> None:
    """A body FRD vector rotated to NED (scipy) then expressed in NWU equals the FLU vector rotated to NWU by
    the converted attitude, whether rotated by scipy or by the control core's R(q)^-1 (eq. (5))."""
    q = _unit(q)
    q_nwu = frames.quat_ned_frd_to_nwu_flu(q)
    v_flu = frames.body_frd_to_flu(v_frd)
    want = C @ _rot(q).apply(v_frd)
    tol = _tol(v_frd)
    np.testing.assert_allclose(frames.vec_ned_to_nwu(tuple(_rot(q).apply(v_frd))), want, atol=tol)
    np.testing.assert_allclose(_rot(q_nwu).apply(v_flu), want, atol=tol)
    np.testing.assert_allclose(pq.rotate_inv(q_nwu, v_flu), want, atol=tol)
    # and earth -> body (eq. (5), R(q)) agrees the same way
    v_ned = C.T @ want
    np.testing.assert_allclose(pq.rotate(q_nwu, tuple(want)), C @ _rot(q).inv().apply(v_ned), atol=tol)


@settings(deadline=None)
@given(quats, st.tuples(*[st.floats(-5, 5, allow_nan=False)] * 3))
def test_body_rates_give_the_same_inertial_angular_velocity(q: tuple[float, ...], w_frd: tuple[float, ...]) -> None:
    q = _unit(q)
    w_flu = frames.body_frd_to_flu(w_frd)
    q_nwu = frames.quat_ned_frd_to_nwu_flu(q)
    omega_ned = _rot(q).apply(w_frd)
    np.testing.assert_allclose(_rot(q_nwu).apply(w_flu), C @ omega_ned, atol=_tol(w_frd))


def test_converted_rates_are_the_rates_of_the_converted_attitude_trajectory() -> None:
    """Spin in NED with a constant FRD body rate (scipy integrates it exactly), convert every attitude to NWU,
    and read the body rate back from the NWU trajectory: it is the converted FLU rate."""
    q0 = Rotation.from_euler("ZYX", [40.0, -25.0, 70.0], degrees=True)  # PX4 yaw, pitch, roll
    w_frd = np.array([0.8, -1.3, 0.5])
    dt = 1e-3
    for t in (0.0, 0.4, 1.7):
        a = frames.quat_ned_frd_to_nwu_flu(_wxyz(q0 * Rotation.from_rotvec(w_frd * t)))
        b = frames.quat_ned_frd_to_nwu_flu(_wxyz(q0 * Rotation.from_rotvec(w_frd * (t + dt))))
        w_read = (_rot(a).inv() * _rot(b)).as_rotvec() / dt  # body-frame increment
        np.testing.assert_allclose(w_read, frames.body_frd_to_flu(tuple(w_frd)), atol=1e-9)
        # and the core's kinematics (11) with the converted rate gives the same derivative
        dq = (np.array(b) * np.sign(np.dot(a, b)) - np.array(a)) / dt
        np.testing.assert_allclose(dq, pq.derivative(a, frames.body_frd_to_flu(tuple(w_frd))), atol=2e-3)


def test_heading_east_is_paper_yaw_minus_90_degrees() -> None:
    """PX4 yaw +90 deg (clockwise seen from above: nose east) is the paper's yaw -90 deg (east = -y, west)."""
    q_ned = _wxyz(Rotation.from_euler("z", 90.0, degrees=True))
    np.testing.assert_allclose(_rot(q_ned).apply([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)  # nose east
    q_nwu = frames.quat_ned_frd_to_nwu_flu(q_ned)
    np.testing.assert_allclose(pq.rotate_inv(q_nwu, (1.0, 0.0, 0.0)), [0.0, -1.0, 0.0], atol=1e-12)
    assert pq.yaw_of(q_nwu) == pytest.approx(-math.pi / 2, abs=1e-12)
    assert _same_rotation(q_nwu, pq.from_yaw(-math.pi / 2))


@pytest.mark.parametrize(
    ("euler_zyx_deg", "nose_nwu", "left_wing_nwu"),
    [
        ((0.0, 30.0, 0.0), (math.cos(math.radians(30)), 0.0, math.sin(math.radians(30))), (0.0, 1.0, 0.0)),
        ((0.0, 0.0, 30.0), (1.0, 0.0, 0.0), (0.0, math.cos(math.radians(30)), math.sin(math.radians(30)))),
        ((180.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)),
        ((-90.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)),
    ],
    ids=["pitch-up-30", "roll-right-30", "nose-south", "nose-west"],
)
def test_known_px4_attitudes_in_the_paper_frame(
    euler_zyx_deg: tuple[float, float, float], nose_nwu: tuple[float, ...], left_wing_nwu: tuple[float, ...]
) -> None:
    """PX4 Euler angles (yaw, pitch, roll about z down, y right, x forward): pitch +30 lifts the nose, roll +30
    drops the right wing (so the left wing rises), yaw 180 points south, yaw -90 west. Written down in NWU."""
    q_nwu = frames.quat_ned_frd_to_nwu_flu(_wxyz(Rotation.from_euler("ZYX", euler_zyx_deg, degrees=True)))
    np.testing.assert_allclose(pq.rotate_inv(q_nwu, (1.0, 0.0, 0.0)), nose_nwu, atol=1e-12)
    np.testing.assert_allclose(pq.rotate_inv(q_nwu, (0.0, 1.0, 0.0)), left_wing_nwu, atol=1e-12)
    up = np.cross(nose_nwu, left_wing_nwu)  # FLU: x cross y = z, the thrust axis
    np.testing.assert_allclose(pq.rotate_inv(q_nwu, (0.0, 0.0, 1.0)), up, atol=1e-12)


@settings(deadline=None)
@given(quats, st.floats(0.0, 20.0))
def test_inertial_thrust_direction_agrees(q: tuple[float, ...], f: float) -> None:
    """PX4's thrust -f along body z (FRD) rotated to NED and converted equals the paper's R(q')^-1 (0, 0, f)."""
    q = _unit(q)
    f_ned = _rot(q).apply([0.0, 0.0, -f])
    q_nwu = frames.quat_ned_frd_to_nwu_flu(q)
    np.testing.assert_allclose(pq.rotate_inv(q_nwu, (0.0, 0.0, f)), C @ f_ned, atol=_tol(f))


# --- local NED <-> geodetic ---------------------------------------------------------------------------------
@given(st.floats(-5000, 5000), st.floats(-5000, 5000), st.floats(-100, 100))
@settings(max_examples=40, deadline=None)
def test_geodetic_round_trip(n: float, e: float, d: float) -> None:
    lat, lon, alt = frames.geodetic_from_local_ned(n, e, d, 47.397742, 8.545594, 488.0)
    back = frames.local_ned_from_geodetic(lat, lon, alt, 47.397742, 8.545594, 488.0)
    np.testing.assert_allclose(back, (n, e, d), atol=1e-6)


def test_geodetic_scale() -> None:
    """1 km north is 1 km of arc on PX4's sphere (radius 6371 km); 1 km east at 60 deg latitude is twice the
    longitude of 1 km east at the equator; up is altitude."""
    lat, lon, alt = frames.geodetic_from_local_ned(1000.0, 0.0, -5.0, 47.0, 8.0, 100.0)
    assert lat - 47.0 == pytest.approx(math.degrees(1000.0 / 6371000.0), rel=1e-9) and lon == 8.0 and alt == 105.0
    _, lon_60, _ = frames.geodetic_from_local_ned(0.0, 1000.0, 0.0, 60.0, 0.0, 0.0)
    _, lon_0, _ = frames.geodetic_from_local_ned(0.0, 1000.0, 0.0, 0.0, 0.0, 0.0)
    assert lon_60 == pytest.approx(2.0 * lon_0, rel=1e-6)
