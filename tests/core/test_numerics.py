"""The numerical domain (docs/model.md, "Numerical domain"): inside it every `exact`/`converged`
solution passes its waypoints to the stated tolerance with finite profiles; just outside, a
one-line DomainError naming the bound; issue 10's findings 11-13 as regressions."""

import math
import warnings

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline import DomainError, InfeasibleError, solve, solve_batch
from pipeline.core import model
from pipeline.core.domain import (
    INPUTS,
    MOVE_MIN,
    POLE_MARGIN,
    Q_MAX,
    T_MAX,
    T_MIN,
    check_batch,
    domain_violations,
    in_domain,
    pole_bound,
    pole_margin,
)
from pipeline.core.solvers import PASS_TOL, STATUSES, pass_tolerance, stop_threshold
from pipeline.paper import FIGURES
from tests.support.strategies import domain_cases, near_r_one_cases

FIG8 = dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=81.7467, a=2.4, n_v=1.91,
            a_v=0.8734)
GRID = np.linspace(0.0, 1.0, 201)


def batch(cases):
    return {k: np.array([c[k] for c in cases], float) for k in INPUTS}


def waypoint_misses(s, c):
    q = s.evaluate(np.array([0.0, c["t_v"], c["t_s"]]))
    return np.abs(q - np.array([c["q0"], c["via"], c["final"]]))


def waypoint_miss(s, c):
    return waypoint_misses(s, c).max()


@settings(max_examples=300, deadline=None)
@given(st.lists(domain_cases(), min_size=1, max_size=6),
       st.sampled_from(["closed-form", "fixed-point"]))
def test_solved_cases_pass_their_waypoints_with_finite_profiles(cases, method):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning reaches a user
        b = solve_batch(batch(cases), method=method, max_iter=2000)
        for k, c in enumerate(cases):
            assert b.status[k] in STATUSES
            if b.status[k] not in ("exact", "converged"):
                continue
            W = max(abs(c["q0"]), abs(c["via"]), abs(c["final"]))
            s = solve(**c, method=method, max_iter=2000)
            assert s.status == b.status[k]
            moves = [m for m in (abs(c["via"] - c["q0"]), abs(c["final"] - c["via"])) if m]
            slack = 0.0 if method == "closed-form" or not moves else 1e-12 * min(moves)
            miss = waypoint_misses(s, c)
            assert miss[0] <= PASS_TOL * W and miss[2] <= PASS_TOL * W
            assert miss[1] <= PASS_TOL * W + slack
            t = GRID * c["t_s"]
            for side in ("left", "right"):
                assert np.isfinite(s.profile(t, side=side)).all()
            assert math.isfinite(s.S_v) and not math.isnan(s.zeta) and not math.isnan(s.zeta_v)


EPS = np.finfo(float).eps


@settings(max_examples=100, deadline=None)
@given(domain_cases())
def test_inaccurate_means_a_real_miss(c):
    """`inaccurate` is said only where the trajectory misses, or may miss by the rounding of r
    (model.step_rounding): near r = 1, or where r is ill-conditioned."""
    try:
        s = solve(**c)
    except InfeasibleError:  # r within a few ulps of 1 (t_v within rounding of t_s, say)
        assert abs(1.0 - model.contraction_rate(c["t_v"], c["t_s"], c["n"], c["a"])) <= 8 * EPS
        return
    W = max(abs(c["q0"]), abs(c["via"]), abs(c["final"]))
    if s.status == "inaccurate":
        assert s.miss > s.allowed == PASS_TOL * W
        # the evaluated miss, plus at the via point the bound on what the rounding of r leaves
        rate = 4 * EPS + model.step_rounding(c["t_v"], c["t_s"], c["n"], c["a"]) * abs(s.r)
        rounding = rate * abs(s.S_v - c["final"])
        if math.isfinite(s.miss):
            assert waypoint_miss(s, c) <= s.miss <= (waypoint_miss(s, c) + rounding) * (1 + 1e-9)
        # no claim on |1 - r|: r itself is ill-conditioned near a pole (measured |1 - r| up to
        # 0.043 on 20,000 draws), not only |S_v - S_f| ~ W / |1 - r| large near r = 1
    else:
        assert s.status == "infeasible" or s.miss <= s.allowed == PASS_TOL * W


def outside(**change):
    c = dict(FIG8)
    c.update(change)
    return c


PB3 = float(pole_bound(3.0))
PB15 = float(pole_bound(1.5))
JUST_OUTSIDE = [
    ("t_s", outside(t_s=T_MAX * 1.001, t_v=1.5), f"t_s <= {T_MAX:g}"),
    ("t_v", outside(t_v=T_MIN * 0.999, a_v=0.0), f"{T_MIN:g} <= t_v"),
    ("q0", outside(q0=Q_MAX * 1.001), f"|q0| <= {Q_MAX:g}"),
    ("via", outside(via=-Q_MAX * 1.001), f"|via| <= {Q_MAX:g}"),
    ("final", outside(final=Q_MAX * 1.001), f"|final| <= {Q_MAX:g}"),
    # a move just below MOVE_MIN x the largest position
    ("via", outside(q0=1e6, via=1e6 + 0.999 * MOVE_MIN * 1e6, final=-1e6), "|via - q0| = 0 or >="),
    ("final", outside(q0=0.0, via=1e6, final=1e6 + 0.999 * MOVE_MIN * 1e6), "|final - via| = 0 or >="),
    ("a", outside(a=PB3 - 0.5 * POLE_MARGIN * 3.0), "rounding margin"),
    ("a_v", outside(a_v=PB15 - 0.5 * POLE_MARGIN * 1.5), "rounding margin"),
]


@pytest.mark.parametrize("name,case,bound", JUST_OUTSIDE, ids=[f"{n}-{b[:12]}" for n, _, b in JUST_OUTSIDE])
def test_just_outside_each_bound_is_one_line_naming_it(name, case, bound):
    for method in ("closed-form", "fixed-point"):
        with pytest.raises(DomainError) as err:
            solve(**case, method=method)
        assert err.value.parameter == name
        text = str(err.value)
        assert "\n" not in text and text.startswith(f"{name} = ") and bound in text
    p = batch([case, FIG8])
    assert in_domain(p).tolist() == [False, True]
    with pytest.raises(DomainError) as err:
        check_batch(p)
    assert err.value.parameter == name
    # study validation: the same one problem, one line per key
    args = {k: case[k] for k in ("q0", "final", "t_s", "n", "a", "via", "t_v", "n_v", "a_v")}
    assert [e.parameter for e in domain_violations(**args)] == [name]


def test_just_inside_each_bound_solves_exactly():
    inside = [
        outside(t_s=T_MAX, t_v=1.5), outside(t_v=T_MIN, a_v=0.0),
        outside(q0=Q_MAX, via=0.0, final=Q_MAX / 2), outside(q0=0.0, via=-Q_MAX, final=-1e6),
        outside(final=Q_MAX, q0=-Q_MAX, via=0.0),
        outside(q0=1e6, via=1e6 + 1.001 * MOVE_MIN * 1e6, final=-1e6),
        outside(a=PB3 - 1.001 * float(pole_margin(3.0))),
        outside(a_v=PB15 - 1.001 * float(pole_margin(1.5))),
    ]
    b = solve_batch(batch(inside))
    assert in_domain(b.inputs).all()
    assert b.status.tolist() == ["exact"] * len(inside), b.messages()


def test_point_to_point_move_bound():
    with pytest.raises(DomainError, match=r"^final = .*\|final - q0\| = 0 or >="):
        solve(1e6, None, 1e6 + 1e-3, None, 3.0, 2.0, 0.5)
    s = solve(1e6, None, 1e6, None, 3.0, 2.0, 0.5)  # a zero move is exact
    assert s.status == "exact" and s.evaluate(1.0) == 1e6 and s.zeta == math.inf


# -- finding 11: tiny times ---------------------------------------------------------------

def test_short_term_reaches_one_exactly_at_its_end():
    """g_T(t) - b computed without cancelling the "- 1" against T/t: P(T) = 1 exactly for any T
    (it was 1.99 at T = 1e-12 with b close to the pole bound: a via miss of 12 degrees)."""
    for T in (1e-16, 1e-12, 1e-9, T_MIN, 1e-3):
        for b in (0.999 * T, T - 1e-3 * T, -1.0):
            assert model.unit_step(T, T, 1.91, b, order=0)[0] == 1.0


def test_tiny_times_are_refused_or_exact():
    for t_v in (1e-16, 1e-12, 1e-8):
        with pytest.raises(DomainError, match=r"^t_v = .* outside the domain: 1e-06 <= t_v"):
            solve(**outside(t_v=t_v, a_v=0.999 * t_v))
    with pytest.raises(DomainError, match=r"^t_s = 1e-20 "):
        solve(**outside(t_s=1e-20, t_v=0.5e-20, a=0.0, a_v=0.0))
    # at the bound: passes all three points
    c = outside(t_v=T_MIN, a_v=0.999 * T_MIN)
    s = solve(**c)
    assert s.status == "exact" and waypoint_miss(s, c) <= 1e-13 * 180
    c = outside(t_s=2 * T_MIN, t_v=T_MIN, a=0.0, a_v=0.0)
    s = solve(**c)
    assert s.status == "exact" and np.isfinite(s.profile(GRID * c["t_s"])).all()


# -- finding 12: large angles and the stopping rule -------------------------------------------

def test_large_angles_are_refused_not_zeroed():
    with pytest.raises(DomainError, match=r"^q0 = 1e\+20 is outside the domain: \|q0\| <= 1e\+12"):
        solve(**outside(q0=1e20))
    # 60 degrees from via to final beside q0 = 1e10: below float64's resolution there
    with pytest.raises(DomainError, match=r"^final = 120.0 .*\|final - via\| = 0 or >= 1e-06"):
        solve(**outside(q0=1e10), method="fixed-point")


@pytest.mark.parametrize("q0", [30.0, 1e5, 1e7, -1e7])
def test_stopping_rule_is_scaled_by_the_motion_not_by_q0(q0):
    """The rule's bound is tol x the shorter move (60), so S_v agrees with the closed form to
    tol x 60 / (1 - r) whatever q0 (scaled by |q0| = 1e7 it stopped 1e-5/(1 - r) away)."""
    c = outside(q0=q0)
    exact = solve(**c)
    for tol in (1e-6, 1e-9, 1e-12):
        s = solve(**c, method="fixed-point", tol=tol)
        assert s.status == "converged"
        # the via point is passed to the rule's own bound (plus rounding), the ends exactly
        miss = waypoint_misses(s, c)
        W = PASS_TOL * max(abs(q0), 180.0)
        assert miss[0] <= W and miss[2] <= W
        assert miss[1] <= W + tol * 60.0
        thr = stop_threshold(tol, q0, 180.0, 120.0, exact.S_v)
        assert thr == max(tol * 60.0, 64 * np.finfo(float).eps * exact.S_v)
        assert abs(s.S_v - exact.S_v) <= 1.01 * thr / (1 - s.r)
        assert abs(s.iterations - s.predicted_iterations) <= 1
        assert s.iterations >= 1


# -- finding 13: an empty term ------------------------------------------------------------------

def test_via_equal_final_is_solved_the_same_by_both_solvers():
    c = outside(via=120.0, n=1.8769, a=1.95, n_v=5.0, a_v=0.5865)
    r = float(model.contraction_rate(1.5, 3.0, 1.8769, 1.95))
    assert float(model.fixed_point(120.0, 120.0, r)) != 120.0  # the formula itself rounds
    cf = solve(**c)
    fp = solve(**c, method="fixed-point")
    assert cf.S_v == fp.S_v == 120.0
    assert cf.zeta == fp.zeta == math.inf and cf.zeta_v == fp.zeta_v
    assert cf.status == "exact" and fp.status == "converged" and fp.iterations == 0
    # from another start the iterate carries rounding; the empty term keeps zeta = inf
    far = solve(**c, method="fixed-point", s_v0=0.0)
    assert far.status == "converged" and far.S_v != 120.0 and far.zeta == math.inf
    b = solve_batch(batch([c, c]), method="fixed-point", s_v0=[0.0, np.nan])
    assert b.zeta.tolist() == [math.inf, math.inf]


def test_via_equal_q0_is_solved_the_same_by_both_solvers():
    c = outside(via=30.0)
    cf, fp = solve(**c), solve(**c, method="fixed-point", tol=0.0)
    assert fp.S_v == pytest.approx(cf.S_v, abs=1e-12)
    assert fp.zeta == pytest.approx(cf.zeta, rel=1e-12) and fp.zeta_v == pytest.approx(cf.zeta_v)
    # r = 0 (t_v deep in the end term's flat start): S_v* = via = q0, an empty via term
    c = outside(via=30.0, t_v=0.01, a_v=0.0)
    assert model.contraction_rate(0.01, 3.0, 81.7467, 2.4) == 0.0
    cf, fp = solve(**c), solve(**c, method="fixed-point")
    assert cf.S_v == fp.S_v == 30.0 and cf.zeta_v == fp.zeta_v == math.inf
    assert cf.zeta == fp.zeta


# -- the check after solving -------------------------------------------------------------------

def test_near_r_one_is_inaccurate_not_exact():
    """t_v within 1e-10 of t_s: r = 1 - 1e-10, S_v ~ 1e12, rounding misses the via point."""
    c = outside(t_v=3.0 * (1 - 1e-10), a_v=0.0, n=5.0, a=1.95)
    cf = solve(**c)
    for s in (cf, solve(**c, method="fixed-point", s_v0=cf.S_v)):  # the iteration would need ~1e11 steps
        assert s.status == "inaccurate"
        W = 180.0
        assert s.miss > s.allowed >= PASS_TOL * W
        assert s.miss >= waypoint_miss(s, c)
    b = solve_batch(batch([c, FIG8]))
    assert b.status.tolist() == ["inaccurate", "exact"]
    msg = b.messages()
    assert msg[1] == "" and msg[0].startswith("inaccurate: the trajectory misses a waypoint by ")
    assert "\n" not in msg[0]
    assert pass_tolerance(b.inputs).tolist() == [PASS_TOL * 180, PASS_TOL * 180]


def _mp_step(t, T, m, b):
    """``P(t; T, m, b)`` in 50-digit arithmetic from its definition (docs/model.md, eq. 1)."""
    t, T, m, b = (mpmath.mpf(float(x)) for x in (t, T, m, b))
    return m ** (t - T) * (m ** T - m ** b) / (m ** (t + T / t - 1) - m ** b)


@settings(max_examples=800, deadline=None)
@given(st.one_of(domain_cases(), near_r_one_cases(), near_r_one_cases()),
       st.sampled_from(["closed-form", "fixed-point"]))
def test_an_exact_or_converged_solution_meets_every_waypoint_by_an_independent_evaluation(c, method):
    """Issue 23: 6 of 732 domain-edge cases were `exact` or `converged` and missed the via point
    by up to 19x the tolerance near r = 1 (the check shared the rounded r). Measured here in
    50-digit arithmetic with the exact r at t_v (S(0) = q0 and S(t_s) = S_f exactly there),
    and by the model's own evaluation at 0, t_v, t_s (what a user gets)."""
    b = solve_batch(batch([c]), method=method, max_iter=2000)
    if b.status[0] not in ("exact", "converged"):
        return
    W = max(abs(c["q0"]), abs(c["via"]), abs(c["final"]))
    moves = [m for m in (abs(c["via"] - c["q0"]), abs(c["final"] - c["via"])) if m]
    slack = 0.0 if method == "closed-form" or not moves else 1e-12 * min(moves)
    with mpmath.workdps(50):
        S_v, final = mpmath.mpf(float(b.S_v[0])), mpmath.mpf(c["final"])
        q_v = S_v + _mp_step(c["t_v"], c["t_s"], c["n"], c["a"]) * (final - S_v)
        assert float(abs(q_v - c["via"])) <= PASS_TOL * W + slack, (float(abs(q_v - c["via"])), W)
    s = solve(**c, method=method, max_iter=2000)
    miss = waypoint_misses(s, c)
    assert miss[0] <= PASS_TOL * W and miss[1] <= PASS_TOL * W + slack and miss[2] <= PASS_TOL * W


def test_inaccurate_is_a_status():
    assert "inaccurate" in STATUSES


@pytest.mark.parametrize("fig", ["fig2", "fig4", "fig6", "fig8", "fig9"])
def test_predicted_iterations_match_the_rule_on_the_article_figures(fig):
    """Fig. 4 (r = 0.996, S_v = -9154): a floor of a few ulps of S_v stalled the residual for 7
    steps beyond the prediction; 64 eps keeps the count exact."""
    s = solve(**FIGURES[fig], method="fixed-point")
    assert s.status == "converged" and abs(s.iterations - s.predicted_iterations) <= 1


def test_a_solved_case_with_a_non_finite_metric_is_inaccurate():
    """A case that passes its waypoints but has a metric that is not finite (its numbers cannot
    be trusted) is ``inaccurate``, naming the metric; the via metrics of a case without a via
    point are NaN by definition and do not count."""
    from pipeline.core.metrics import METRICS
    from pipeline.run.cases import _checked_metrics

    m = {k: np.ones(3) for k in METRICS}
    m["continuity"] = np.array(["C1", "C1", "-"], object)
    m["j_peak"][0] = np.inf
    for k in ("overshoot_2", "v_peak_2", "a_peak_2", "j_peak_2", "dv_tv", "da_tv", "dj_tv"):
        m[k][2] = np.nan
    status = np.array(["exact", "converged", "exact"], object)
    status, message = _checked_metrics(status, np.full(3, "", object), m,
                                       np.array([1.0, 1.0, np.nan]))
    assert list(status) == ["inaccurate", "converged", "exact"]
    assert message[0] == "inaccurate: j_peak is not finite"
    m["v_peak_2"][1] = np.nan  # a via case lacking a via metric
    status, _ = _checked_metrics(np.array(["exact"] * 3, object), np.full(3, "", object), m,
                                 np.array([1.0, 1.0, np.nan]))
    assert list(status) == ["inaccurate", "inaccurate", "exact"]
