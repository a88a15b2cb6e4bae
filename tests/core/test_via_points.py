"""k via points (docs/model.md, "13. Several via points"): the triangular system against an
independent 30-digit solution, the generalized iteration, k = 1 against the scalar API bit for
bit, the per-term continuity rules, the per-via metrics and the one-line domain errors."""

import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pipeline import DomainError, InfeasibleError, solve, solve_batch
from pipeline.core import model
from pipeline.core.domain import INPUTS, pole_bound
from pipeline.core.metrics import step_metrics
from tests.support.strategies import bases, margins, positions, resolvable, via_cases


@st.composite
def multi_cases(draw, k=st.integers(2, 5), first=0.0):
    """A valid case with ``k`` via points: solve()'s keyword arguments with sequences; the via
    times after ``first`` (a C1 or C2 rule needs ``t_j > 1``)."""
    k = draw(k) if isinstance(k, st.SearchStrategy) else k
    ts = draw(st.floats(first + 0.5 if first else 0.5, 12.0))
    gaps = draw(st.lists(st.floats(0.2, 1.0), min_size=k + 1, max_size=k + 1))
    times = first + (ts - first) * np.cumsum(gaps)[:-1] / sum(gaps)
    w = resolvable(*(draw(positions) for _ in range(k + 2)))
    return dict(q0=w[0], via=list(w[1:-1]), final=w[-1], t_v=[float(t) for t in times], t_s=ts,
                n=draw(bases), a=float(pole_bound(ts)) - draw(margins),
                n_v=[draw(bases) for _ in range(k)],
                a_v=[float(pole_bound(t)) - draw(margins) for t in times])


def as_batch(cases):
    """Cases of equal k as solve_batch's inputs, the via inputs (N, k)."""
    return {key: np.array([c[key] for c in cases], float) for key in INPUTS}


# --- an independent 30-digit reference: the full linear system, solved by LU ---------------

def mp_step(t, T, m, b):
    """P(t; T, m, b) (docs/model.md, "2. The unit homotopy step") in mpmath, held after T."""
    t, T, m, b = (mp.mpf(x) for x in (t, T, m, b))
    if t <= 0:
        return mp.mpf(0)
    t = min(t, T)
    g = t + T / t - 1
    return m ** (t - T) * abs(m**T - m**b) / abs(m**g - m**b)


def mp_solution(c):
    """S_1..S_k from S(t_j) = theta_j, the whole k x k system by mpmath's LU (no triangular
    structure used), and the trajectory as a function of t."""
    k = len(c["via"])
    T = [*c["t_v"], c["t_s"]]
    m, b = [*c["n_v"], c["n"]], [*c["a_v"], c["a"]]

    def H(i, t):
        return mp_step(t, T[i], m[i], b[i])

    # S(t) = q0 (1 - H_0) + sum_i S_i (H_i - H_(i+1)) + S_f H_k
    A = mp.matrix(k, k)
    rhs = mp.matrix(k, 1)
    for j in range(k):
        t = c["t_v"][j]
        for i in range(k):
            A[j, i] = H(i, t) - H(i + 1, t)
        rhs[j] = c["via"][j] - c["q0"] * (1 - H(0, t)) - c["final"] * H(k, t)
    S = mp.lu_solve(A, rhs)
    S = [S[i] for i in range(k)]

    def q(t):
        stops = [mp.mpf(c["q0"]), *S, mp.mpf(c["final"])]
        return stops[0] + sum((stops[i + 1] - stops[i]) * H(i, t) for i in range(k + 1))

    return S, q


@pytest.mark.parametrize("k", [2, 3, 5])
def test_exact_solution_matches_30_digit_arithmetic(k):
    mp.mp.dps = 30
    rng = np.random.default_rng(k)
    checked = 0
    for _ in range(12):
        c = _random_case(rng, k)
        s = solve(**c)
        if s.status != "exact" or np.abs(s.S_v).max() > 1e5:
            continue  # ill-conditioned (some r_j near 1): the check after solving covers it
        S_ref, q = mp_solution(c)
        for got, want in zip(s.S_v, S_ref, strict=True):
            assert abs(got - float(want)) <= 1e-9 * max(1.0, abs(float(want)))
        W = max(abs(c["q0"]), abs(c["final"]), *map(abs, c["via"]))
        t = np.array([0.0, *c["t_v"], c["t_s"]])
        want = np.array([c["q0"], *c["via"], c["final"]])
        assert np.abs(s.evaluate(t) - want).max() <= 1e-10 * W
        # derivatives inside each segment against 30-digit differentiation
        knots = [0.0, *c["t_v"], c["t_s"]]
        ts = [lo + f * (hi - lo) for lo, hi in zip(knots[:-1], knots[1:], strict=True)
              for f in (0.3, 0.7)]
        got = s.profile(np.array(ts), order=3)
        for d in (1, 2, 3):
            ref = np.array([float(mp.diff(q, mp.mpf(x), d)) for x in ts])
            scale = max(1.0, np.abs(ref).max())
            np.testing.assert_allclose(got[d], ref, rtol=0, atol=1e-7 * scale)
        checked += 1
    assert checked >= 6


def _random_case(rng, k):
    ts = rng.uniform(1.0, 8.0)
    gaps = rng.uniform(0.3, 1.0, k + 1)
    times = ts * np.cumsum(gaps)[:-1] / gaps.sum()
    w = resolvable(*rng.uniform(-360, 360, k + 2))
    return dict(q0=w[0], via=list(w[1:-1]), final=w[-1], t_v=list(times), t_s=ts,
                n=math.exp(rng.uniform(0.1, 4)), a=float(pole_bound(ts)) - rng.uniform(0.1, 4),
                n_v=list(np.exp(rng.uniform(0.1, 4, k))),
                a_v=[float(pole_bound(t)) - rng.uniform(0.1, 4) for t in times])


def test_the_documented_example():
    s = solve(30, [180, 90, 150], 120, [1, 2, 2.8], 4, 5, 1.5, [2.5, 3, 2], [0.3, 0.8, 1])
    np.testing.assert_allclose(s.S_v, [221.47823, -427.96114, 183.19002], atol=5e-6)
    np.testing.assert_allclose(s.r, [0.33333, 0.86982, 0.52524], atol=5e-6)
    assert s.status == "exact" and s.zeta_v.shape == (3,)


# --- the generalized iteration --------------------------------------------------------------

def system_matrix(c):
    """A of S(t_.) = A S + b (float64, from model.step_matrix): the triangular system."""
    col = {k: np.array([c[k]], float) for k in ("t_s", "n", "a")}
    P = model.step_matrix(np.array([c["t_v"]]), col["t_s"], col["n"], col["a"],
                          np.array([c["n_v"]]), np.array([c["a_v"]]))
    k = len(c["via"])
    A = np.zeros((k, k))
    for j in range(k):
        A[j, j] = 1.0 - P[j][j + 1][0]
        for i in range(j + 1, k):
            A[j, i] = P[j][i][0] - P[j][i + 1][0]
    return A


@settings(max_examples=60, deadline=None)
@given(multi_cases(), st.sampled_from([1e-9, 1e-12]))
def test_iteration_agrees_with_the_closed_form_when_every_rate_is_below_one(c, tol):
    exact = solve(**c)
    assume(exact.status == "exact" and exact.r.max() <= 0.99)
    s = solve(**c, method="fixed-point", tol=tol, max_iter=20_000)
    assume(s.predicted_iterations <= 20_000)
    assert s.status == "converged"
    A = system_matrix(c)
    assert np.allclose(np.diag(A), 1 - exact.r, rtol=0, atol=1e-15)
    assert np.all(np.tril(A, -1) == 0)
    # |S - S*| <= |A^-1| |residual|, the residual within the stopping rule's bound
    res = s.trace[[f"residual[{j}]" for j in range(len(c["via"]))]].iloc[-1].to_numpy()
    scale = max(1.0, np.abs(exact.S_v).max(), abs(c["q0"]), abs(c["final"]))
    bound = np.abs(np.linalg.inv(A)) @ (np.abs(res) + 1e-13 * scale)
    assert np.all(np.abs(s.S_v - exact.S_v) <= 1.01 * bound + 1e-12 * scale)
    assert len(s.trace) == s.iterations + 1
    assert list(s.trace.columns[:1 + len(c["via"])]) == ["i", *(f"S_v[{j}]" for j in range(len(c["via"])))]
    # the count predicted from the largest rate is an estimate for k > 1 (docs/model.md §13)
    assert 0 <= s.predicted_iterations < math.inf


@st.composite
def diverging_cases(draw):
    """A case whose via point ``j`` sits near sqrt of the next term's time, that term's shape
    near its pole bound with a steep base: r_j > 1 (docs/model.md §6: t_v 1.8, t_s 3, n 50,
    a 2.46 gives r = 2.516).  Consecutive waypoints at least 1 apart."""
    c = draw(multi_cases(k=st.integers(2, 4)))
    k = len(c["via"])
    j = draw(st.integers(0, k - 1))
    T = [*c["t_v"], c["t_s"]]
    if T[j + 1] < 1.5:  # stretch every time so that the next term lasts at least 1.5
        scale = 1.5 / T[j + 1]
        c["t_v"], c["t_s"] = [t * scale for t in c["t_v"]], c["t_s"] * scale
        T = [*c["t_v"], c["t_s"]]
    t_j = math.sqrt(T[j + 1]) * draw(st.floats(0.97, 1.03))
    earlier = np.array(c["t_v"][:j])
    if j and earlier[-1] >= 0.9 * t_j:  # squeeze the earlier via times before t_j
        earlier = earlier * 0.9 * t_j / earlier[-1]
    c["t_v"] = [*map(float, earlier), t_j, *c["t_v"][j + 1:]]
    c["t_s"] = max(c["t_s"], c["t_v"][-1] * 1.01)
    c["a"] = min(c["a"], float(pole_bound(c["t_s"])) - 0.05)
    c["a_v"] = [min(b, float(pole_bound(t)) - 0.5) for b, t in zip(c["a_v"], c["t_v"], strict=True)]
    T = [*c["t_v"], c["t_s"]]
    shape = (draw(st.floats(20.0, 200.0)), float(pole_bound(T[j + 1])) - draw(st.floats(1e-3, 2e-2)))
    if j + 1 == k:
        c["n"], c["a"] = shape
    else:
        c["n_v"][j + 1], c["a_v"][j + 1] = shape
    w = [c["q0"], *c["via"], c["final"]]
    assume(min(abs(x - y) for x, y in zip(w[:-1], w[1:], strict=True)) >= 1.0)
    return c


@settings(max_examples=40, deadline=None)
@given(diverging_cases())
def test_iteration_diverges_when_one_rate_exceeds_one(c):
    exact = solve(**c)
    assume(exact.status == "exact" and exact.r.max() > 1.2)
    s = solve(**c, method="fixed-point")
    assert s.status == "diverged" and s.iterations <= 25 and s.predicted_iterations == math.inf
    # the start's error e (S_v0 = via): its last component evolves alone, e_k <- r_k e_k (the
    # iteration matrix is upper triangular), the others are driven by the later ones
    j = int(np.argmax(exact.r))
    res = np.abs(s.trace[f"residual[{j}]"].to_numpy())
    assert res[-1] > res[0]
    t = np.array([0.0, *c["t_v"], c["t_s"]])  # the closed form still passes every waypoint
    W = max(1.0, np.abs(exact.S_v).max())
    assert np.abs(exact.evaluate(t) - [c["q0"], *c["via"], c["final"]]).max() <= 1e-9 * W


def test_a_zero_diagonal_is_infeasible_unless_its_right_hand_side_vanishes():
    a = math.log2(16 / 3)  # n = 2, t_v = 2, t_s = 4: r = 1 (tests/core/test_solvers.py)
    with pytest.raises(InfeasibleError, match=r"r\[1\]"):
        solve(0.0, [5.0, 10.0], 20.0, [1.0, 2.0], 4.0, 2.0, a, 2.0, 0.5)
    s = solve(0.0, [5.0, 20.0], 20.0, [1.0, 2.0], 4.0, 2.0, a, 2.0, 0.5)
    assert s.status == "exact" and s.S_v[1] == 20.0 and s.zeta == math.inf
    assert s.evaluate(1.0) == pytest.approx(5.0, abs=1e-12)
    b = solve_batch(as_batch([dict(q0=0.0, via=[5.0, 10.0], final=20.0, t_v=[1.0, 2.0], t_s=4.0,
                                   n=2.0, a=a, n_v=[2.0, 2.0], a_v=[0.5, 0.5])]))
    assert b.status[0] == "infeasible" and np.isnan(b.S_v).all() and b.messages()[0]


# --- k = 1 is today's scalar API, bit for bit ----------------------------------------------

def _equal(x, y):
    np.testing.assert_array_equal(np.asarray(x, float), np.asarray(y, float))


@settings(max_examples=150, deadline=None)
@given(via_cases(), st.sampled_from(["closed-form", "fixed-point"]), st.sampled_from([1e-12, 0.0]))
def test_one_via_point_as_a_sequence_equals_the_scalar_api_bit_for_bit(c, method, tol):
    one = solve(**c, method=method, tol=tol, max_iter=3000)
    seq = solve(**{**c, **{k: [c[k]] for k in ("via", "t_v", "n_v", "a_v")}}, method=method,
                tol=tol, max_iter=3000)
    for f in ("S_v", "zeta", "zeta_v", "r", "predicted_iterations", "miss", "allowed"):
        _equal(np.atleast_1d(getattr(one, f)), np.atleast_1d(getattr(seq, f)))
    assert (one.status, one.iterations) == (seq.status, seq.iterations)
    if one.trace is not None:
        _equal(one.trace.to_numpy(), seq.trace.to_numpy())
    t = np.linspace(0.0, c["t_s"], 41)
    for side in ("left", "right"):
        _equal(one.profile(t, side=side), seq.profile(t, side=side))


@settings(max_examples=20, deadline=None)
@given(st.lists(via_cases(), min_size=2, max_size=6))
def test_batches_of_one_via_point_per_column_equal_flat_batches(cases):
    flat = {k: np.array([c[k] for c in cases], float) for k in INPUTS}
    cols = {k: v[:, None] if k in ("via", "t_v", "n_v", "a_v") else v for k, v in flat.items()}
    a, b = solve_batch(flat), solve_batch(cols)
    _equal(a.S_v, b.S_v[:, 0])
    _equal(a.r, b.r[:, 0])
    _equal(a.miss, b.miss)
    m1, mk = a.metrics(samples=101), b.metrics(samples=101)
    _equal(m1["overshoot"], mk["overshoot"])
    _equal(np.stack([m1["v_peak_1"], m1["v_peak_2"]], 1), mk["v_peak_seg"])
    _equal(np.stack([m1["overshoot_1"], m1["overshoot_2"]], 1), mk["overshoot_seg"])
    _equal(m1["dv_tv"], mk["dv_tv"][:, 0])
    _equal(m1["jerk_max"], mk["jerk_max"])
    _equal(m1["q_max"], mk["q_max"])
    assert list(m1["continuity"]) == list(mk["continuity"][:, 0])


# --- per-term continuity and the metrics -----------------------------------------------------

@settings(max_examples=30, deadline=None)
@given(multi_cases(k=st.integers(2, 4), first=1.1),
       st.lists(st.sampled_from(["free", "c1", "c2"]), min_size=4, max_size=4))
def test_continuity_at_each_via_time_follows_its_own_terms_rule(c, rules):
    k = len(c["via"])
    rules = rules[:k]
    assume(all(t > 1.05 for t in c["t_v"]))
    n_v = ["c2" if r == "c2" else min(m, 1.5) for r, m in zip(rules, c["n_v"], strict=True)]
    a_v = [r if r != "free" else b for r, b in zip(rules, c["a_v"], strict=True)]
    s = solve(**{**c, "n_v": n_v, "a_v": a_v})
    assume(s.status == "exact")
    b = solve_batch(as_batch([{**c, "n_v": list(s.n_v), "a_v": list(s.a_v)}]))
    m = b.metrics(samples=201)
    assert m["continuity"].shape == (1, k) and m["v_peak_seg"].shape == (1, k + 1)
    terms = np.diff([c["q0"], *s.S_v])
    for j, rule in enumerate(rules):
        jump = -terms[j] * model.unit_step(c["t_v"][j], c["t_v"][j], s.n_v[j], s.a_v[j])[1:]
        np.testing.assert_allclose(m["dv_tv"][0, j], jump[0], rtol=1e-9, atol=1e-9 * m["v_peak"][0])
        if rule == "c1":
            assert m["continuity"][0, j] in ("C1", "C2") and abs(m["dv_tv"][0, j]) <= 1e-8 * m["v_peak"][0]
        elif rule == "c2":
            assert m["continuity"][0, j] == "C2"
        elif abs(jump[0]) > 1e-3 * m["v_peak"][0]:
            assert m["continuity"][0, j] == "C0"


def test_per_segment_metrics_of_three_via_points():
    c = dict(q0=30.0, via=[180.0, 90.0, 150.0], final=120.0, t_v=[1.0, 2.0, 2.8], t_s=4.0, n=5.0,
             a=1.5, n_v=[2.5, 3.0, 2.0], a_v=[0.3, 0.8, 1.0])
    b = solve_batch(as_batch([c]))
    m = b.metrics()
    s = solve(**c)
    t = np.linspace(0.0, 4.0, 40_001)
    q = s.evaluate(t)
    assert m["q_max"][0] == pytest.approx(q.max(), rel=1e-9, abs=1e-6)
    knots = [0.0, 1.0, 2.0, 2.8, 4.0]
    wp = [30.0, 180.0, 90.0, 150.0, 120.0]
    for seg in range(4):
        inside = (t >= knots[seg]) & (t <= knots[seg + 1])
        over = max(0.0, q[inside].max() - max(wp[seg], wp[seg + 1]),
                   min(wp[seg], wp[seg + 1]) - q[inside].min())
        assert m["overshoot_seg"][0, seg] == pytest.approx(over, rel=1e-6, abs=1e-6)
        left = (t > knots[seg]) & (t <= knots[seg + 1])  # left limits up to its end
        v = np.abs(s.evaluate(t[left], 1))
        assert m["v_peak_seg"][0, seg] >= v.max() - 1e-9 * v.max()
    assert m["overshoot"][0] == m["overshoot_seg"][0].max()
    # jumps at every t_i, right minus left
    for j, tj in enumerate(c["t_v"]):
        jump = s.evaluate(tj, 1, side="right") - s.evaluate(tj, 1, side="left")
        assert m["dv_tv"][0, j] == pytest.approx(jump, rel=1e-9)
    assert list(m["continuity"][0]) == ["C0", "C0", "C0"]
    one = step_metrics(model.via_point_terms(30.0, 200.0, 120.0, 1.5, 3.0, 5.0, 1.95, 5.0, 0.5865),
                       1.5, 3.0, 30.0, 180.0, 120.0)
    assert one["continuity"].shape == (1,)


# --- bad inputs ------------------------------------------------------------------------------

GOOD = dict(q0=0.0, via=[10.0, 5.0], final=20.0, t_v=[1.0, 2.0], t_s=3.0, n=2.0, a=0.5,
            n_v=[2.0, 2.0], a_v=[0.2, 0.5])


@pytest.mark.parametrize("change,name", [
    (dict(t_v=[1.0, 2.0, 2.5]), "t_v"),
    (dict(n_v=[2.0, 2.0, 2.0]), "n_v"),
    (dict(a_v=[0.2]), "a_v"),
    (dict(t_v=[2.0, 1.0]), "t_v[1]"),
    (dict(t_v=[1.0, 1.0]), "t_v[1]"),
    (dict(t_v=[1.0, 3.0]), "t_v[1]"),
    (dict(t_v=[1.0, 3.5]), "t_v[1]"),
    (dict(t_v=[-1.0, 2.0]), "t_v[0]"),
    (dict(via=[10.0, math.nan]), "via[1]"),
    (dict(t_v=[math.nan, 2.0]), "t_v[0]"),
    (dict(n_v=[2.0, 0.5]), "n_v[1]"),
    (dict(a_v=[0.2, 2.0]), "a_v[1]"),
    (dict(a_v=[0.2, "c3"]), "a_v[1]"),
    (dict(via=[]), "t_v"),
])
def test_bad_via_points_are_one_line_domain_errors(change, name):
    with pytest.raises(DomainError) as err:
        solve(**{**GOOD, **change})
    assert err.value.parameter == name
    assert str(err.value).startswith(f"{name} = ") and "\n" not in str(err.value)


def test_a_bad_batch_row_names_its_via_point():
    rows = [GOOD, {**GOOD, "t_v": [1.0, 3.0]}]
    with pytest.raises(DomainError) as err:
        solve_batch(as_batch(rows))
    assert err.value.parameter == "t_v[1]" and "\n" not in str(err.value)


def test_rules_apply_to_every_via_point_or_per_via_point():
    c = dict(q0=0.0, via=[40.0, 10.0], final=30.0, t_v=[1.5, 2.5], t_s=4.0, n=3.0, a=1.0)
    s = solve(**c, n_v=1.9, a_v="c1")
    assert s.a_v[0] == pytest.approx(1.5 - math.log(1.5) / math.log(1.9))
    assert s.a_v[1] == pytest.approx(2.5 - math.log(2.5) / math.log(1.9))
    s = solve(**c, n_v=[1.9, "c2"], a_v=["c1", "c2"])
    assert s.n_v[1] == pytest.approx(math.exp(2 / 1.5))
    with pytest.raises(DomainError, match=r"^n_v\[1\] = "):
        solve(**c, n_v=[1.9, 2.0], a_v=["c1", "c2"])
