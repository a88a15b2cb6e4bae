"""Solvers: closed form and the article's fixed-point iteration (9), domain, infeasibility."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import pipeline
from pipeline import DomainError, InfeasibleError, solve, solve_batch
from pipeline.core import model
from tests.support.strategies import invalid_via_cases, point_cases, via_cases


def scale_of(c, S_v):
    return max(1.0, abs(c["q0"]), abs(c["via"]), abs(c["final"]), abs(S_v))


@settings(max_examples=300, deadline=None)
@given(via_cases())
def test_closed_form_passes_all_three_points(c):
    s = solve(**c)
    assert s.status == "exact"
    t = np.array([0.0, c["t_v"], c["t_s"]])
    q = s.evaluate(t)
    tol = 1e-9 * scale_of(c, s.S_v)
    assert q[0] == c["q0"]
    assert abs(q[1] - c["via"]) <= tol
    assert abs(q[2] - c["final"]) <= tol


@settings(max_examples=200, deadline=None)
@given(point_cases())
def test_point_to_point_passes_both_ends(c):
    s = solve(c["q0"], None, c["final"], None, c["t_s"], c["n"], c["a"])
    q = s.evaluate(np.array([0.0, c["t_s"]]))
    assert q[0] == c["q0"]
    assert abs(q[1] - c["final"]) <= 1e-12 * max(1.0, abs(c["q0"]), abs(c["final"]))
    assert math.isnan(s.S_v) and s.iterations == 0 and s.status == "exact"


@settings(max_examples=300, deadline=None)
@given(via_cases(), st.sampled_from([1e-6, 1e-9, 1e-12]))
def test_fixed_point_converges_iff_r_below_one(c, tol):
    exact = solve(**c)
    r = exact.r
    threshold = pipeline.core.solvers.stop_threshold(tol, c["q0"], c["via"], c["final"], exact.S_v)
    predicted = pipeline.predicted_iterations(r, c["via"], exact.S_v, threshold)
    assume(predicted <= 20_000 or r >= 1)
    s = solve(**c, method="fixed-point", tol=tol, max_iter=20_000)
    assert s.predicted_iterations == predicted
    if r < 1:
        assert s.status == "converged"
        # agreement with the closed form within the stopping rule's own bound
        bound = pipeline.core.solvers.stop_threshold(tol, c["q0"], c["via"], c["final"], s.S_v) / (1 - r)
        assert abs(s.S_v - exact.S_v) <= 1.01 * bound + 1e-13 * scale_of(c, exact.S_v) / (1 - r)
        # exact up to the rounding of the iterates: an ulp of the scale a step accumulates to
        # eps scale / (1 - r) in S_v, i.e. eps scale / (threshold (1 - r)) steps of the count
        # (r = 0.9962 at tol 1e-12: 16 steps; 2 were measured)
        drift = (np.finfo(float).eps * scale_of(c, exact.S_v) / (threshold * (1 - r))
                 if threshold > 0 else 0.0)  # nothing moves: 0 steps predicted and taken
        assert abs(s.iterations - predicted) <= 1 + drift, (s.iterations, predicted, drift)
        assert len(s.trace) == s.iterations + 1
    else:
        assert s.status in ("diverged", "converged")
        if s.status == "diverged":
            assert s.iterations <= 25
            res = np.abs(s.trace["residual"].to_numpy())
            assert res[-1] >= res[0]


def test_trace_columns_and_geometric_decay():
    s = solve(-12, 5, 30, 1.5, 3, 2.5, -1.4, 2, 0.05, method="fixed-point")
    tr = s.trace
    assert list(tr.columns) == ["i", "S_v", "zeta", "zeta_v", "residual"]
    assert tr["i"].tolist() == list(range(s.iterations + 1))
    ratios = (tr["residual"].iloc[1:10].to_numpy() / tr["residual"].iloc[0:9].to_numpy())
    np.testing.assert_allclose(ratios, s.r, rtol=1e-9)
    # residual is S(t_v) - via for each iterate
    t_v = np.array([1.5])
    for i in (0, 3, s.iterations):
        S_i = tr["S_v"].iloc[i]
        q = model.via_point(t_v, -12, S_i, 30, 1.5, 3, 2.5, -1.4, 2, 0.05, order=0)[0, 0]
        assert q - 5 == pytest.approx(tr["residual"].iloc[i], abs=1e-12)


def test_divergence_is_detected_early():
    # r > 1: a = 2.4 close to the pole bound for t_s = 3 with a steep n
    c = dict(q0=0.0, via=10.0, final=20.0, t_v=1.8, t_s=3.0, n=50.0, a=2.46, n_v=2.0, a_v=0.5)
    r = model.contraction_rate(1.8, 3.0, 50.0, 2.46)
    assert r > 1
    s = solve(**c, method="fixed-point", max_iter=100_000)
    assert s.status == "diverged" and s.iterations == 25
    exact = solve(**c)  # the closed form still solves it
    assert exact.evaluate(1.8) == pytest.approx(10.0, abs=1e-9 * max(1, abs(exact.S_v)))


def test_r_equal_one_is_infeasible_not_division_by_zero():
    # n = 2, t_v = 2, t_s = 4: g(t_v) = 3 and r = 1 exactly when 2**a = 16/3 (a < 3: valid)
    a = math.log2(16 / 3)
    assert abs(model.contraction_rate(2.0, 4.0, 2.0, a) - 1.0) < 1e-15
    with pytest.raises(InfeasibleError, match="r = P"):
        solve(0.0, 10.0, 20.0, 2.0, 4.0, 2.0, a, 2.0, 0.5)
    with pytest.raises(InfeasibleError):
        solve(0.0, 10.0, 20.0, 2.0, 4.0, 2.0, a, 2.0, 0.5, method="fixed-point")
    # via == final is then solvable: any S_v passes the via point; S_v = S_f is returned
    s = solve(0.0, 20.0, 20.0, 2.0, 4.0, 2.0, a, 2.0, 0.5)
    assert s.evaluate(2.0) == pytest.approx(20.0, abs=1e-12)
    b = solve_batch(dict(q0=[0.0], via=[10.0], final=[20.0], t_v=[2.0], t_s=[4.0], n=[2.0],
                         a=[a], n_v=[2.0], a_v=[0.5]))
    assert b.status[0] == "infeasible" and math.isnan(b.S_v[0])


@settings(max_examples=300, deadline=None)
@given(invalid_via_cases())
def test_every_invalid_draw_names_its_parameter(drawn):
    case, name = drawn
    with pytest.raises(DomainError) as err:
        solve(**case)
    assert err.value.parameter == name
    assert str(err.value).startswith(f"{name} = ")
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(method="newton"), "method"),
        (dict(tol=-1.0), "tol"),
        (dict(tol=math.nan), "tol"),
        (dict(max_iter=-3), "max_iter"),
        (dict(s_v0=math.inf), "s_v0"),
    ],
)
def test_solver_options_are_checked(kwargs, name):
    with pytest.raises(DomainError) as err:
        solve(30, 180, 120, 1.5, 3, 5, 1.95, 5, 0.5865, **kwargs)
    assert err.value.parameter == name


def test_pole_inside_proposition_bound_is_rejected():
    """n = 2, a = 2.8 < t_s = 3 satisfies Proposition 1 but has poles at t = 1.119 and 2.681
    (docs/model.md, "Validity domain")."""
    with pytest.raises(DomainError, match="a = 2.8"):
        solve(30, 180, 120, 1.5, 3, 2, 2.8, 2, 0.5)


@settings(max_examples=50, deadline=None)
@given(st.lists(via_cases(), min_size=1, max_size=8), st.sampled_from(["closed-form", "fixed-point"]))
def test_batch_equals_single_solves(cases, method):
    keys = ["q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v"]
    b = solve_batch({k: [c[k] for c in cases] for k in keys}, method=method, max_iter=2000)
    for i, c in enumerate(cases):
        s = solve(**c, method=method, max_iter=2000)
        assert b.status[i] == s.status
        assert b.iterations[i] == s.iterations
        np.testing.assert_equal(b.S_v[i], s.S_v)
