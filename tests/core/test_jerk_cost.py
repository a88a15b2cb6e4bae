"""The jerk cost (integral of j^2) and the metrics of piecewise motions at their knots.

Exact on polynomials, converged on the homotopy, unbounded where a derivative jumps.
"""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from pipeline import solve_batch
from pipeline.baselines.williams import polynomial_profile, williams_coefficients, williams_through
from pipeline.core import jerk_cost, shapes
from pipeline.core.domain import pole_bound
from pipeline.core.metrics import trajectory_metrics
from tests.core.test_metrics import ruled_cases
from tests.support.strategies import positions, via_cases

KEYS = ["q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v"]


def batch(cases):
    return solve_batch({k: [c[k] for c in cases] for k in KEYS})


def exact_cost(coefficients, lo, hi):
    """int_lo^hi q'''(t)^2 dt of the polynomial (lowest degree first), in rational arithmetic
    from the float coefficients and bounds, rounded once (numpy's Polynomial in float64 was
    1.3e-12 off at degree 10, coefficients of 1e5: a random draw, vias 0 0 153 28.5 0)."""
    c = [Fraction(float(x)) for x in coefficients]
    j = [c[i] * i * (i - 1) * (i - 2) for i in range(3, len(c))]  # of x^(i - 3)
    lo, hi = Fraction(float(lo)), Fraction(float(hi))
    return float(sum(a * b * (hi ** (p + q + 1) - lo ** (p + q + 1)) / (p + q + 1)
                     for p, a in enumerate(j) for q, b in enumerate(j)))


def raw_cost(b, n):
    """The homotopy's graded quadrature with ``n`` nodes per sub-interval (no jump rule)."""
    p = b.inputs
    breaks = np.stack([np.zeros_like(p["t_s"]), p["t_v"], p["t_s"]], axis=1)
    t, w = jerk_cost.nodes(breaks, jerk_cost.GRADED, n)
    return jerk_cost.integrate(b.profiles(t, "left")[3], w)


@settings(max_examples=40, deadline=None)
@given(positions, positions, positions, st.floats(0.3, 20.0), st.floats(0.1, 0.9))
def test_williams_jerk_cost_equals_the_closed_form_integral_of_its_squared_jerk(q0, via, final,
                                                                               t_s, u):
    t_v = u * t_s
    c = williams_coefficients(q0, via, final, t_v, t_s)[None]
    m = trajectory_metrics(lambda t, side: polynomial_profile(c, t), [t_v], [t_s], [q0], [via],
                           [final], knots=np.zeros((1, 0)))
    exact = exact_cost(c[0], 0.0, t_s)
    assert m["jerk_cost"][0] == pytest.approx(exact, rel=1e-12, abs=1e-300)
    assert np.isfinite(m["j_peak"][0]) and m["continuity"][0] == "C2"


@settings(max_examples=20, deadline=None)
@given(st.lists(positions, min_size=3, max_size=5), positions, positions, st.floats(1.0, 10.0))
@example(vias=[0.0, 0.0, 153.0, 28.5, 0.0], q0=1.0, final=0.0, t_s=1.0)  # see exact_cost
def test_williams_through_k_via_points_has_its_exact_jerk_cost(vias, q0, final, t_s):
    k = len(vias)
    t_v = t_s * np.arange(1, k + 1) / (k + 1)
    c, center = williams_through(q0, np.array([vias]), final, t_v[None], t_s)
    nan = np.full(1, np.nan)
    m = trajectory_metrics(lambda t, side: polynomial_profile(c, t - center[:, None]), nan, [t_s],
                           [q0], nan, [final], knots=np.zeros((1, 0)))
    exact = exact_cost(c[0], -center[0], t_s - center[0])
    assert m["jerk_cost"][0] == pytest.approx(exact, rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(via_cases(), min_size=5, max_size=10))
@example(cases=[dict(q0=0.0, via=0.0, final=1.0, t_v=16.875, t_s=18.0, n=math.e,
                     a=6.4852813742385695, n_v=math.exp(0.5), a_v=7.161150862577491)] * 5)
def test_the_homotopys_graded_quadrature_is_converged_doubling_its_nodes(cases):
    b = batch(cases)
    b = b.subset(b.status == "exact")
    once, twice = raw_cost(b, jerk_cost.NODES), raw_cost(b, 2 * jerk_cost.NODES)
    assert np.all(np.abs(once - twice) <= 1e-9 * np.abs(twice))


#: log-uniform from 1e-8 to 1: a shape's distance below its pole bound (x max(1, T))
_pole_gaps = st.floats(math.log(1e-8), 0.0).map(math.exp)


@st.composite
def near_pole_cases(draw):
    """A case of :func:`via_cases` with the via term's shape, the end term's or both within
    1e-8 to 1 (x max(1, T)) of their pole bounds: a jerk bump at ``sqrt(T)`` (``T >= 1``) or at
    ``T`` (``T < 1``) of half-width down to ~1e-4 of it."""
    c = draw(via_cases())
    which = draw(st.sampled_from(["via", "end", "both"]))
    if which != "end":
        c["a_v"] = float(pole_bound(c["t_v"])) - draw(_pole_gaps) * max(1.0, c["t_v"])
    if which != "via":
        c["a"] = float(pole_bound(c["t_s"])) - draw(_pole_gaps) * max(1.0, c["t_s"])
    return c


#: The pole points' cuts of a mesh three times as fine there (every i, not every third) and
#: about twice as deep as :data:`pipeline.core.jerk_cost.POLE_OFFSETS`.
FINE_POLES = (np.concatenate([-(2.0 ** -np.arange(1, 41)), 2.0 ** -np.arange(1, 41)]),
              -(2.0 ** -np.arange(1, 81)))


@settings(max_examples=30, deadline=None)
@given(st.lists(near_pole_cases(), min_size=3, max_size=6))
@example(cases=[dict(q0=0.0, via=0.0, final=1.0, t_v=16.875, t_s=18.0, n=math.e,
                     a=6.4852813742385695, n_v=math.exp(0.5), a_v=7.161150862577491)] * 3)
def test_the_quadrature_is_converged_with_shapes_near_their_pole_bounds(cases):
    """A shape 0.055 below its pole bound at t_v = 16.875 (the example) moved the cost by 1.2e-9
    doubling the nodes, 1e-3 below by 80 % (20 against 160 nodes): before the pole points'
    cuts, 16 equal parts were all the mesh had there. The cost against a mesh three times as
    fine and twice as deep at the pole points with twice the nodes, to 1e-9 plus 4x the
    profile's own rounding there (measured: <= 5e-10 on 300 cases, gaps to 1e-8; 3.2e-9 in
    4,500 random ones, all within their rounding)."""
    b = batch(cases)
    b = b.subset(b.status == "exact")
    p = b.inputs
    breaks = np.stack([np.zeros_like(p["t_s"]), p["t_v"], p["t_s"]], axis=1)
    t, w = jerk_cost.nodes(breaks, jerk_cost.GRADED, 2 * jerk_cost.NODES, FINE_POLES)
    fine = jerk_cost.integrate(b.profiles(t, "left")[3], w)
    tol = 1e-9 + 4 * _pole_rounding(p)
    assert np.all(np.abs(raw_cost(b, jerk_cost.NODES) - fine) <= tol * fine)


def _pole_rounding(p):
    """The relative rounding of a profile at a term's pole point: ``g_T(t) - b`` is computed to
    about ``eps max(|b|, 1)`` there, ``gap`` itself, so a bump dominating the cost carries
    ``eps max(|b|, 1) / gap`` of it; the larger of the two terms' (N,)."""
    out = np.zeros_like(p["t_s"])
    for T, shape in (("t_v", "a_v"), ("t_s", "a")):
        gap = pole_bound(p[T]) - p[shape]
        out = np.maximum(out, np.finfo(float).eps * np.maximum(np.abs(p[shape]), 1.0) / gap)
    return out


@settings(max_examples=20, deadline=None)
@given(st.lists(ruled_cases("c2"), min_size=3, max_size=6))
def test_a_c2_homotopy_has_a_finite_jerk_cost_the_kernel_path_equals(cases):
    b = batch(cases)
    b = b.subset(b.status == "exact")
    m = b.metrics()
    assert list(m["continuity"]) == ["C2"] * b.S_v.size
    assert np.all(np.isfinite(m["j_peak"]))
    twice = raw_cost(b, 2 * jerk_cost.NODES)
    assert np.all(np.abs(m["jerk_cost"] - twice) <= 1e-9 * twice)


def test_a_c1_or_c0_homotopy_has_an_unbounded_jerk_cost_and_its_sides_peaks():
    fig8 = dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=81.7467, a=2.4, n_v=1.91)
    b = batch([{**fig8, "a_v": shapes.c1_a_v(1.5, 1.91)}, {**fig8, "a_v": 0.5}])
    m = b.metrics()
    assert list(m["continuity"]) == ["C1", "C0"]
    assert np.all(m["jerk_cost"] == np.inf)
    assert np.all(np.isfinite(m["j_peak"]))  # the homotopy's j_peak is its sides' (the design goal)
    ref = trajectory_metrics(b.profiles, *(b.inputs[k] for k in ("t_v", "t_s", "q0", "via", "final")))
    assert np.all(ref["jerk_cost"] == np.inf)


def test_the_jerk_cost_of_k_c2_via_points_is_finite_converged_and_in_seconds_scales_as_u_to_the_minus_5():
    t_v = [1.5, 2.5, 3.5]
    n_v, a_v = shapes.via_shapes(t_v, "c2", "c2")
    p = dict(q0=[10.0], via=[[40.0, 25.0, 60.0]], final=[5.0], t_v=[t_v], t_s=[4.5], n=[3.0],
             a=[1.0], n_v=[n_v], a_v=[a_v])
    b = solve_batch(p)
    assert b.status[0] == "exact"
    m = b.metrics()
    assert list(m["continuity"][0]) == ["C2"] * 3
    breaks = np.array([[0.0, *t_v, 4.5]])
    t, w = jerk_cost.nodes(breaks, jerk_cost.GRADED, 2 * jerk_cost.NODES)
    assert m["jerk_cost"][0] == pytest.approx(jerk_cost.integrate(b.profiles(t)[3], w)[0], rel=1e-9)
    u = 0.5  # the same model in t / u: every time halved
    half = solve_batch({**p, "t_v": [[x * u for x in t_v]], "t_s": [4.5 * u], "time_unit": [u]})
    assert half.metrics()["jerk_cost"][0] == pytest.approx(m["jerk_cost"][0] / u**5, rel=1e-12)


# --- piecewise motions: knots ------------------------------------------------------------------

def piecewise(pieces, t, side):
    """A piecewise polynomial motion: ``pieces`` = [(start, coefficients in t - start)], the
    piece that starts at a knot taken on its right (its left limit: the piece before)."""
    starts = np.array([s for s, _ in pieces])
    i = np.searchsorted(starts, t, side="left" if side == "left" else "right") - 1
    i = np.clip(i, 0, len(pieces) - 1)
    out = np.zeros((4,) + t.shape)
    for k, (s, c) in enumerate(pieces):
        m = i == k
        out[:, m] = polynomial_profile(np.array(c)[None], (t[m] - s)[None])[:, 0]
    return out


def knot_metrics(pieces, t_end):
    knots = np.array([[s for s, _ in pieces[1:]]])
    return trajectory_metrics(lambda t, side: piecewise(pieces, t, side), [np.nan], [t_end], [0.0],
                              [np.nan], [1.0], knots=knots)


def test_an_acceleration_jump_at_a_knot_makes_the_jerk_unbounded_and_the_motion_c1():
    # bang-bang: a = +4 on [0, 1/2], -4 on [1/2, 1] (rest to rest over 1 in 1 s)
    m = knot_metrics([(0.0, [0.0, 0.0, 2.0]), (0.5, [0.5, 2.0, -2.0])], 1.0)
    assert m["continuity"][0] == "C1"
    assert m["j_peak"][0] == np.inf and m["jerk_cost"][0] == np.inf
    assert m["jerk_min"][0] == -np.inf and m["jerk_max"][0] == 0.0  # only a drop inside
    assert m["a_peak"][0] == pytest.approx(4.0, rel=1e-12) and m["v_peak"][0] == pytest.approx(2.0)
    assert m["v_end"][0] == pytest.approx(0.0, abs=1e-12) and m["a_end"][0] == pytest.approx(-4.0)


def test_a_velocity_jump_at_a_knot_makes_acceleration_and_jerk_unbounded_and_the_motion_c0():
    m = knot_metrics([(0.0, [0.0, 1.0]), (0.5, [0.5, 2.0])], 0.75)
    assert m["continuity"][0] == "C0"
    assert m["a_peak"][0] == np.inf and m["j_peak"][0] == np.inf and m["jerk_cost"][0] == np.inf
    assert m["jerk_max"][0] == np.inf and m["jerk_min"][0] == -np.inf
    assert m["v_peak"][0] == pytest.approx(2.0)


def test_a_jerk_jump_at_a_knot_keeps_the_motion_c2_with_its_one_sided_jerk_and_exact_cost():
    # a cubic spline's kind of knot: q, v, a continuous at t = 1, the jerk 6 -> -12
    left = [0.0, 0.0, 0.0, 1.0]  # t^3
    right = [1.0, 3.0, 3.0, -2.0]  # continues q, v = 3, a = 6 at t = 1
    m = knot_metrics([(0.0, left), (1.0, right)], 2.0)
    assert m["continuity"][0] == "-"  # point to point: no via class, and no jump of v or a
    assert m["j_peak"][0] == pytest.approx(12.0, rel=1e-12)
    assert m["jerk_max"][0] == pytest.approx(6.0) and m["jerk_min"][0] == pytest.approx(-12.0)
    assert m["jerk_cost"][0] == pytest.approx(36.0 * 1 + 144.0 * 1, rel=1e-12)


def test_a_jump_below_the_continuity_tolerance_is_not_one():
    eps = 1e-6  # the acceleration 4 -> 4 - 4e-6 at t = 1/2: below 1e-4 of its peak
    m = knot_metrics([(0.0, [0.0, 0.0, 2.0]), (0.5, [0.5, 2.0, 2.0 - 2 * eps])], 1.0)
    assert m["continuity"][0] == "-" and np.isfinite(m["j_peak"][0])
    assert np.isfinite(m["jerk_cost"][0])
