"""Control allocation (39)-(47) and the baselines, checked against an independent lexicographic LP."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from tiltlink.control.allocation import Clip, PlusPrioritized, Prioritized, SequentialDesaturation, make_allocator
from tiltlink.control.geometry import Geometry
from tiltlink.wire.vehicle_config import plus_layout, x_layout

U_MIN, U_MAX, KAPPA, L = 0.2, 3.4, 0.016, 0.17
PLUS = Geometry("plus", *plus_layout(L), L, U_MIN, U_MAX, KAPPA)
X = Geometry("x", *x_layout(0.2), 0.2, 0.0, 5.0, 0.02)
ASYM = Geometry(
    "custom", ((0.21, -0.06), (-0.12, 0.18), (0.15, 0.22), (-0.17, -0.14)), (-1, -1, 1, 1), 0.25, 0.1, 4.0, 0.018
)
LAYOUTS = {"plus": PLUS, "x": X, "asym": ASYM}

virtual = st.tuples(st.floats(-2.0, 22.0), st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-0.4, 0.4))


TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}  # HiGHS default: 1e-7


def lp_range(g: Geometry, row: int, fixed: dict[int, float]) -> tuple[float, float]:
    """[min, max] of (B u)[row] over u in the box with (B u)[k] = fixed[k] (to within 1e-9: a value fixed by an
    earlier stage on the boundary of its range is otherwise infeasible by the solver's tolerance)."""
    B = np.array(g.B)
    eps = 1e-9
    a_ub = np.array([s * B[k] for k in fixed for s in (1.0, -1.0)]) if fixed else None
    b_ub = np.array([s * x + eps for x in fixed.values() for s in (1.0, -1.0)]) if fixed else None
    bounds = [(g.u_min, g.u_max)] * 4
    lo = linprog(B[row], A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs", options=TIGHT)
    hi = linprog(-B[row], A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs", options=TIGHT)
    assert lo.status == 0 and hi.status == 0
    return lo.fun, -hi.fun


def lexicographic(g: Geometry, v, keep_direction: bool):
    """Independent reference: stage-by-stage LPs over the rotor box (no formula shared with the code)."""
    f, tx, ty, tz = v
    B = np.array(g.B)
    bounds = [(g.u_min, g.u_max)] * 4
    if keep_direction:
        # max α s.t. B_xy u = α (τx, τy), u in box, 0 <= α <= 1; variables (u, α)
        c = np.zeros(5)
        c[4] = -1.0
        a_eq = np.zeros((2, 5))
        a_eq[0, :4], a_eq[0, 4] = B[1], -tx
        a_eq[1, :4], a_eq[1, 4] = B[2], -ty
        res = linprog(c, A_eq=a_eq, b_eq=[0.0, 0.0], bounds=[*bounds, (0.0, 1.0)], method="highs", options=TIGHT)
        assert res.status == 0
        htx, hty = res.x[4] * tx, res.x[4] * ty
    else:  # the printed (42)-(43): componentwise onto the (τx, τy) box
        bx, by = lp_range(g, 1, {}), lp_range(g, 2, {})
        htx, hty = min(max(tx, bx[0]), bx[1]), min(max(ty, by[0]), by[1])
    f_lo, f_hi = lp_range(g, 0, {1: htx, 2: hty})
    hf = min(max(f, f_lo), f_hi)
    z_lo, z_hi = lp_range(g, 3, {0: hf, 1: htx, 2: hty})
    htz = min(max(tz, z_lo), z_hi)
    return np.array([hf, htx, hty, htz])


def check_feasible(g: Geometry, a) -> None:
    assert len(a.u) == 4
    for u in a.u:
        assert g.u_min - 1e-12 <= u <= g.u_max + 1e-12
    np.testing.assert_allclose(g.mix(a.u), (a.f, *a.tau), atol=1e-9)


@pytest.mark.parametrize("name", ["plus", "x", "asym"])
@given(v=virtual)
@settings(max_examples=60, deadline=None)
def test_prioritized_matches_lexicographic_lp(name, v):
    g = LAYOUTS[name]
    alloc = make_allocator(g, "prioritized")
    assert isinstance(alloc, PlusPrioritized if name == "plus" else Prioritized)
    a = alloc(*v)
    check_feasible(g, a)
    ref = lexicographic(g, v, keep_direction=name != "plus")
    np.testing.assert_allclose((a.f, *a.tau), ref, atol=1e-6)


@pytest.mark.parametrize("name", ["plus", "x", "asym"])
@given(frac=st.tuples(*(st.floats(0.0, 1.0),) * 4))
@settings(max_examples=60, deadline=None)
def test_attainable_inputs_pass_unchanged(name, frac):
    g = LAYOUTS[name]
    u = tuple(g.u_min + s * (g.u_max - g.u_min) for s in frac)
    v = g.mix(u)
    for kind in ("prioritized", "clip"):
        a = make_allocator(g, kind)(*v)
        np.testing.assert_allclose((a.f, *a.tau), v, atol=1e-9)
        np.testing.assert_allclose(a.u, u, atol=1e-9)
        assert not (a.tilt_limited or a.thrust_limited or a.yaw_limited)
    a = make_allocator(g, "px4", airmode=2)(*v)
    np.testing.assert_allclose((a.f, *a.tau), v, atol=1e-9)


@pytest.mark.parametrize("name", ["plus", "x", "asym"])
@given(v=virtual, frac=st.tuples(*(st.floats(0.0, 1.0),) * 4))
@settings(max_examples=100, deadline=None)
def test_prioritized_shortcut_is_the_staged_result(name, v, frac):
    """An attainable v skips the stages (u = B⁻¹ v at once): the stages' result, bit for bit inside the attainable
    set, within rounding on its boundary (where the stages clip the demand by an ulp and the shortcut keeps it)."""
    g = LAYOUTS[name]
    alloc = Prioritized(g)
    u = tuple(g.u_min + (0.01 + 0.98 * s) * (g.u_max - g.u_min) for s in frac)
    assert alloc(*g.mix(u)) == alloc.staged(*g.mix(u))
    edge = tuple(g.u_min + round(s) * (g.u_max - g.u_min) for s in frac)  # a vertex of the attainable set
    for demand in (g.mix(edge), v):
        fast, staged = alloc(*demand), alloc.staged(*demand)
        np.testing.assert_allclose((fast.f, *fast.tau, *fast.u), (staged.f, *staged.tau, *staged.u), atol=1e-12)
        assert fast[3:] == staged[3:]


@given(v=virtual)
@settings(max_examples=200, deadline=None)
def test_general_method_equals_printed_formulas_on_the_plus_layout(v):
    """Stages 2 and 3 of the general method are (44)-(47) on the plus layout; stage 1 differs only in keeping
    the direction of (τx, τy) instead of clipping each component."""
    printed = PlusPrioritized(PLUS)(*v)
    general = Prioritized(PLUS)(*v)
    if not printed.tilt_limited:
        np.testing.assert_allclose((general.f, *general.tau), (printed.f, *printed.tau), atol=1e-9)
        assert (general.thrust_limited, general.yaw_limited) == (printed.thrust_limited, printed.yaw_limited)
    else:
        assert general.tilt_limited
        # same direction as the demand
        assert abs(general.tau[0] * v[2] - general.tau[1] * v[1]) < 1e-9


def test_priority_order_on_the_recovery_demand():
    """Fig. 8: a large roll/pitch demand with a large yaw demand: yaw is given up first, thrust next."""
    a = PlusPrioritized(PLUS)(5.13, 0.3, -0.2, 0.15)
    assert a.tau[:2] == (0.3, -0.2) and not a.tilt_limited  # roll/pitch met exactly
    assert a.yaw_limited and abs(a.tau[2]) < 0.15
    b = PlusPrioritized(PLUS)(12.0, 0.5, 0.0, 0.0)
    assert b.thrust_limited and b.f == pytest.approx(4 * U_MAX - 0.5 / L)  # (44)


def test_yaw_interval_collapses_when_roll_torque_is_at_its_bound():
    """paper-notes erratum 6: with |τx| = τ_max,xy the applied τz is pinned (≈ 0.033 N m at hover), not zero."""
    t_max = (U_MAX - U_MIN) * L
    a = PlusPrioritized(PLUS)(0.523 * 9.81, t_max, 0.0, 0.0)
    assert a.yaw_limited
    assert a.tau[2] == pytest.approx(-KAPPA * (4 * U_MAX - 0.523 * 9.81 - 2 * (U_MAX - U_MIN)), abs=1e-12)
    assert abs(a.tau[2]) == pytest.approx(0.033, abs=1e-3)


def test_x_layout_attainable_torques_are_a_diamond():
    """paper-notes erratum 7: |τx| + |τy| <= √2 l (u_max - u_min) for the X layout."""
    bound = math.sqrt(2.0) * 0.2 * 5.0
    a = Prioritized(X)(10.0, 3.0, 3.0, 0.0)
    assert a.tilt_limited
    assert abs(a.tau[0]) + abs(a.tau[1]) == pytest.approx(bound, rel=1e-9)
    assert a.tau[0] == pytest.approx(a.tau[1])  # direction kept


def test_clip_baseline_is_per_rotor_clipping():
    v = (5.13, 0.5, 0.0, 0.1)
    a = Clip(PLUS)(*v)
    raw = PLUS.unmix(v)
    np.testing.assert_allclose(a.u, np.clip(raw, U_MIN, U_MAX))
    assert a.tilt_limited  # clipping changes the roll torque too: the problem the paper fixes


def test_px4_airmode_differences():
    """Low thrust with a large roll demand: airmode 0 may not raise thrust, so roll shrinks; airmode 1 raises
    thrust and keeps roll. A large yaw demand at hover is cut in airmode 0 while roll/pitch stay exact."""
    low = (1.2, 0.3, 0.0, 0.0)
    a0 = SequentialDesaturation(PLUS, 0)(*low)
    a1 = SequentialDesaturation(PLUS, 1)(*low)
    assert a0.tilt_limited and not a1.tilt_limited
    assert a1.thrust_limited and a1.f > low[0]
    assert a0.f <= low[0] + 1e-9
    yaw = SequentialDesaturation(PLUS, 0)(5.13, 0.2, 0.1, 0.3)
    assert yaw.yaw_limited and not yaw.tilt_limited
    for g in LAYOUTS.values():
        for mode in (0, 1, 2):
            check_feasible(g, SequentialDesaturation(g, mode)(14.0, 0.9, -0.7, 0.3))


def test_bad_requests_are_refused():
    with pytest.raises(ValueError, match="unknown allocation"):
        make_allocator(PLUS, "magic")
    with pytest.raises(ValueError, match="MC_AIRMODE"):
        SequentialDesaturation(PLUS, 3)
    with pytest.raises(ValueError, match="plus layout"):
        PlusPrioritized(X)
    with pytest.raises(ValueError, match="singular"):
        Geometry("custom", ((0.1, 0.0), (0.2, 0.0), (0.3, 0.0), (0.4, 0.0)), (1, -1, 1, -1), 0.4, 0.0, 1.0, 0.01)
