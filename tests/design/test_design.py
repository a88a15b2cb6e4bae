"""Automatic shape design (pipeline.design), multi-joint motions (pipeline.design.motion), design
studies (pipeline.study [design]/robot/[joints]) and their expansion (pipeline.design.rows).

Real searches with small budgets (no mocks); every claim is checked by re-evaluating the
returned parameters independently (pipeline.core.model, pipeline.core.solvers, pipeline.core.metrics).
"""

from __future__ import annotations

import copy
import hashlib
import math
import multiprocessing
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pipeline.core import model, shapes
from pipeline.core.domain import domain_violations, pole_bound
from pipeline.core.metrics import trajectory_metrics
from pipeline.core.solvers import solve, solve_batch
from pipeline.design import Goals, design, design_motion, evaluate, non_dominated, pareto_front
from pipeline.design.evaluation import SEARCH_MARGIN, violation
from pipeline.design.search import _polish
from pipeline.design.space import attainable, decode, prepare, search_space
from pipeline.robot.robots import ROBOTS_DIR, load_robot
from pipeline.run.cases import solve_chunk
from pipeline.study import StudyError, case_id, load_study, parse_study
from tests.support.strategies import positions, resolvable

STUDIES = Path(__file__).resolve().parents[2] / "studies"
LINE = r"^study\.toml: [A-Za-z0-9_.\[\]-]+: [^\n]+$"
FIG8 = dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0)
FIG8_SHAPES = dict(n=81.7467, a=2.4, n_v=1.91, a_v=0.8734)
KEYS = ("q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v")
CONTINUITY = {0: "C0", 1: "C1", 2: "C2"}
REST = {0: "none", 1: "v", 2: "va"}
#: Sampling of the independent re-evaluations (finer than the design's own 501 / 40).
FINE = dict(samples=2001, refine=60)


def fine_metrics(params: dict) -> dict:
    """trajectory_metrics of one parameter set, solved independently, at FINE sampling."""
    b = solve_batch({k: np.array([float(params[k])]) for k in KEYS})
    assert b.status[0] == "exact"
    q = b.inputs
    m = trajectory_metrics(b.profiles, q["t_v"], q["t_s"], q["q0"], q["via"], q["final"], **FINE)
    return {k: (v[0] if np.ndim(v) else v) for k, v in m.items()}


def span(p) -> float:
    return max(abs(p["via"] - p["q0"]), abs(p["final"] - p["via"]))


def in_domain(p, i=None) -> list:
    g = (lambda k: float(p[k][i])) if i is not None else (lambda k: float(p[k]))
    return domain_violations(g("q0"), g("final"), g("t_s"), g("n"), g("a"), via=g("via"),
                             t_v=g("t_v"), n_v=g("n_v"), a_v=g("a_v"))


def passes_waypoints(p, rel=1e-9):
    s = solve(**{k: float(p[k]) for k in KEYS})
    scale = max(1.0, abs(p["q0"]), abs(p["via"]), abs(p["final"]))
    got = s.evaluate(np.array([0.0, p["t_v"], p["t_s"]]))
    assert abs(got[0] - p["q0"]) <= rel * scale
    assert abs(got[1] - p["via"]) <= rel * scale
    assert abs(got[2] - p["final"]) <= rel * scale
    return s


# ---------------------------------------------------------------- 1. closed-form goal rules


@st.composite
def goal_cases(draw):
    """A problem (waypoints at least 1 apart, 1.05 < t_v < 5, t_s > t_v), continuity and rest
    levels, fixed or free times (minimize "t_s": a time-scale coordinate too), and candidate
    coordinates X (K, d) inside the bounds of ``_space``."""
    q0 = draw(positions)
    via = q0 + draw(st.sampled_from([-1, 1])) * draw(st.floats(1.0, 300.0))
    final = via + draw(st.sampled_from([-1, 1])) * draw(st.floats(1.0, 300.0))
    t_v = draw(st.floats(1.05, 5.0, exclude_min=True, exclude_max=True))
    t_s = t_v + draw(st.floats(0.05, 10.0))
    problem = dict(q0=q0, via=via, final=final, t_v=t_v, t_s=t_s)
    via_level, end_level = draw(st.integers(0, 2)), draw(st.integers(0, 2))
    free = draw(st.integers(0, 3)) == 0
    goals = Goals(continuity=CONTINUITY[via_level], rest=REST[end_level],
                  **({"minimize": "t_s", "v_max": 1.0} if free else {}))
    names, bounds = search_space(goals, via_level, end_level)
    assert ("scale" in names) == free
    k = draw(st.integers(1, 6))
    rows = [[draw(st.floats(lo, hi)) for lo, hi in bounds] for _ in range(k)]
    X = np.array(rows, float).reshape(k, len(names))
    return problem, goals, via_level, end_level, names, X


def _rounding(f, x):
    """4 ulps of ``x`` times ``|f'(x)|`` (a central difference, step 1e-7 relative): what the
    rounding of ``x`` alone can move ``f`` by."""
    h = 1e-7 * np.maximum(np.abs(x), 1e-300)
    slope = (f(x + h) - f(x - h)) / (2 * h)
    return 4.0 * np.abs(slope) * np.spacing(np.abs(x))


@settings(max_examples=300, deadline=None)
@given(goal_cases())
@example(({"q0": 0.0, "via": -1.0, "final": -2.0, "t_v": 1.21875, "t_s": 4.4375},
          Goals(continuity="C0", rest="v", minimize="t_s", v_max=1.0), 0, 1,
          ["n_v", "a_v", "n", "scale"], np.array([[0.0, 0.0, 1.0, -1.484375]])))
def test_closed_form_rules_give_the_continuity_they_promise(case):
    problem, goals, via_level, end_level, names, X = case
    assert attainable(goals, problem)[:2] == (via_level, end_level)  # all attainable here
    p = decode(X, problem, names, via_level, end_level)
    for k in KEYS:
        assert p[k].shape == (X.shape[0],)
    # A rule has no finite shape only at a (scaled) duration at or too close to 1 s; such a
    # candidate is no trajectory for the search (evaluate marks it infeasible).
    finite = np.all([np.isfinite(p[k]) for k in KEYS], axis=0)
    lost = ((via_level >= 1) & (p["t_v"] < 1.003)) | ((end_level >= 1) & (p["t_s"] < 1.003))
    assert np.all(finite | lost)
    if not goals.free_times:
        assert finite.all()
    _, G = evaluate(p, goals, samples=11, refine=1)
    assert np.all(G[~finite, 0] > 0)
    assume(finite.any())
    p = {k: v[finite] for k, v in p.items()}
    # inside the validity domain: n, n_v > 1, a, a_v strictly below the pole bounds
    assert np.all(p["n"] > 1) and np.all(p["n_v"] > 1)
    assert np.all(p["a"] < pole_bound(p["t_s"])) and np.all(p["a_v"] < pole_bound(p["t_v"]))
    for i in range(p["n"].size):
        assert in_domain(p, i) == []
    r = model.contraction_rate(p["t_v"], p["t_s"], p["n"], p["a"])
    assume(np.all(np.abs(1.0 - r) > 1e-9))
    S_v = model.fixed_point(p["via"], p["final"], r)
    jumps = model.via_jumps(p["q0"], S_v, p["t_v"], p["n_v"], p["a_v"])
    via_scale = np.maximum(1.0, np.abs(S_v - p["q0"]))
    end = model.via_point(p["t_s"], p["q0"], S_v, p["final"], p["t_v"], p["t_s"], p["n"],
                          p["a"], p["n_v"], p["a_v"])
    end_scale = np.maximum(1.0, np.abs(p["final"] - S_v))
    # The acceleration tolerance carries one factor ln m: the step's second derivative is a sum
    # of terms ~ (ln m)^2 that cancel (C2 at t_v = 1.05 has ln n_v = 40); rounding observed
    # below 1e-11 on both scales.
    # A rule's shape is exact up to its own rounding (an ulp of a_v, of a), which moves the
    # promised zero by the sensitivity to that shape: 8.5e7 at t_s = 1.0057, n = 9e302 (an end
    # velocity of 3e-9, found by a random draw). Measured by central differences (a test only).
    def jump(k, a_v):
        return model.via_jumps(p["q0"], S_v, p["t_v"], p["n_v"], a_v)[k]

    def at_end(k, a):
        return model.via_point(p["t_s"], p["q0"], S_v, p["final"], p["t_v"], p["t_s"], p["n"],
                               a, p["n_v"], p["a_v"])[k]

    if via_level >= 1:  # C1: no velocity jump at t_v
        tol = 1e-9 * via_scale + _rounding(lambda x: jump(0, x), p["a_v"])
        assert np.all(np.abs(jumps[0]) <= tol), jumps[0] / tol
    if via_level == 2:  # C2: no acceleration jump either
        tol = (1e-9 * via_scale * np.maximum(1.0, np.log(p["n_v"]))
               + _rounding(lambda x: jump(1, x), p["a_v"]))
        assert np.all(np.abs(jumps[1]) <= tol), jumps[1] / tol
    if end_level >= 1:  # rest "v": zero final velocity
        tol = 1e-9 * end_scale + _rounding(lambda x: at_end(1, x), p["a"])
        assert np.all(np.abs(end[1]) <= tol), end[1] / tol
    if end_level == 2:  # rest "va": zero final acceleration too
        tol = (1e-9 * end_scale * np.maximum(1.0, np.log(p["n"]))
               + _rounding(lambda x: at_end(2, x), p["a"]))
        assert np.all(np.abs(end[2]) <= tol), end[2] / tol
    # the trajectory passes its waypoints (S(t_v) = via by the fixed point, S(t_s) = final)
    left = model.via_point(p["t_v"], p["q0"], S_v, p["final"], p["t_v"], p["t_s"], p["n"],
                           p["a"], p["n_v"], p["a_v"], order=0)[0]
    scale = np.maximum.reduce([np.ones_like(S_v), np.abs(S_v), np.abs(p["final"])])
    assert np.all(np.abs(left - p["via"]) <= 1e-9 * scale)
    assert np.all(np.abs(end[0] - p["final"]) <= 1e-9 * scale)


def test_c0_and_no_rest_leave_the_jumps_and_the_end_free():
    """Without the rules the same coordinates give clearly nonzero jumps and end velocity."""
    goals = Goals()  # C0, rest none
    names, bounds = search_space(goals, 0, 0)
    assert names == ["n_v", "a_v", "n", "a"]
    lo, hi = np.array(bounds).T
    X = lo + (hi - lo) * np.random.default_rng(1).random((64, 4))
    p = decode(X, FIG8, names, 0, 0)
    r = model.contraction_rate(p["t_v"], p["t_s"], p["n"], p["a"])
    S_v = model.fixed_point(p["via"], p["final"], r)
    dv = model.via_jumps(p["q0"], S_v, p["t_v"], p["n_v"], p["a_v"])[0]
    v_end = model.via_point(p["t_s"], p["q0"], S_v, p["final"], p["t_v"], p["t_s"], p["n"],
                            p["a"], p["n_v"], p["a_v"])[1]
    assert np.max(np.abs(dv) / np.abs(S_v - p["q0"])) > 1e-2
    assert np.max(np.abs(v_end) / np.abs(p["final"] - S_v)) > 1e-2
    # and C1 (resp. rest "v") on the same problem removes exactly that freedom
    names1, bounds1 = search_space(Goals(continuity="C1", rest="v"), 1, 1)
    assert names1 == ["n_v", "n"] and bounds1 == [(0.0, 1.0), (0.0, 1.0)]


# ---------------------------------------------------------------- 2. known answers


def test_c2_and_full_rest_at_fixed_times_is_the_closed_form():
    goals = Goals(continuity="C2", rest="va")
    assert search_space(goals, 2, 2) == ([], [])
    d = design(FIG8, goals, population=5, generations=2)
    assert d.status == "optimal" and d.message == ""
    assert (d.best["n_v"], d.best["a_v"]) == shapes.c2_via_shape(FIG8["t_v"])
    assert (d.best["n"], d.best["a"]) == shapes.rest2_shape(FIG8["t_s"])
    assert {k: d.best[k] for k in FIG8} == FIG8
    m = fine_metrics(d.best)
    assert abs(m["dv_tv"]) <= 1e-9 * m["v_peak"] and abs(m["da_tv"]) <= 1e-9 * m["a_peak"]
    assert abs(m["v_end"]) <= 1e-9 * m["v_peak"] and abs(m["a_end"]) <= 1e-9 * m["a_peak"]
    assert d.values["j_peak"] == pytest.approx(m["j_peak"], rel=1e-6)


def test_one_free_coordinate_matches_a_dense_scan():
    """C2 at t_v, rest "v": only the end base n is free; minimize the peak jerk."""
    goals = Goals(continuity="C2", rest="v", minimize="j_peak")
    names, bounds = search_space(goals, 2, 1)
    assert names == ["n"] and bounds == [(0.0, 1.0)]
    d = design(FIG8, goals, population=10, generations=20)
    assert d.status == "optimal"

    def scan(x):
        v, G = evaluate(decode(x[:, None], FIG8, names, 2, 1), goals, 501, 40)
        return np.where(violation(G) <= 0, v["j_peak"], np.inf)

    x = np.linspace(0.0, 1.0, 801)
    j = scan(x)
    k = int(np.argmin(j))
    x2 = np.linspace(x[max(k - 1, 0)], x[min(k + 1, x.size - 1)], 201)  # zoom on the best cell
    best = min(j[k], scan(x2).min())
    assert np.isfinite(best)
    assert d.values["j_peak"] <= best * (1 + 1e-3)
    # the design is what it claims: C2 at t_v, zero end velocity, its value re-measured
    m = fine_metrics(d.best)
    assert abs(m["dv_tv"]) <= 1e-9 * m["v_peak"] and abs(m["da_tv"]) <= 1e-9 * m["a_peak"]
    assert abs(m["v_end"]) <= 1e-9 * m["v_peak"]
    assert d.values["j_peak"] == pytest.approx(m["j_peak"], rel=1e-6)


# ---------------------------------------------------------------- 3. hard constraints


MONO = dict(q0=0.0, via=40.0, final=100.0, t_v=1.5, t_s=3.0)


def loose_limits() -> dict:
    """1.5 times the peaks of a feasible design at t_s = 3 (so shorter designs exist)."""
    d0 = design(MONO, Goals(continuity="C1", rest="v", no_overshoot=True), population=5,
                generations=10)
    assert d0.status == "optimal"
    return dict(v_max=1.5 * d0.values["v_peak"], a_max=1.5 * d0.values["a_peak"])


@pytest.mark.parametrize("make, seed", [
    (lambda: Goals(continuity="C1", rest="v", no_overshoot=True, minimize="t_s",
                   **loose_limits()), 0),
    # Regression: this design touches v_max and j_max; the search's coarse peaks were ~1e-7
    # below the final full-sampling ones, and the design came back "infeasible" (j_max = 1200:
    # peak 1200.00008) until the search kept a margin below the limits (SEARCH_MARGIN).
    (lambda: Goals(no_overshoot=True, minimize="t_s", v_max=60.0, a_max=120.0, j_max=1200.0), 0),
])
def test_designs_meet_limits_and_no_overshoot(make, seed):
    goals = make()
    d = design(MONO, goals, seed=seed, population=8, generations=20)
    assert d.status == "optimal", d.message
    b = d.best
    assert b["t_v"] / b["t_s"] == pytest.approx(MONO["t_v"] / MONO["t_s"], rel=1e-12)
    assert b["t_s"] < MONO["t_s"]  # the limits are loose at t_s = 3: a shorter design exists
    passes_waypoints(b)
    assert in_domain(b) == []
    m = fine_metrics(b)
    ratios = [m[peak] / getattr(goals, lim) for lim, peak in
              (("v_max", "v_peak"), ("a_max", "a_peak"), ("j_max", "j_peak"))]
    assert max(ratios) <= 1 + 1e-6, ratios
    assert max(ratios) > 0.9  # a limit binds: t_s cannot shrink further
    assert m["overshoot"] <= 1e-9 * span(b)
    if goals.continuity == "C1":
        assert abs(m["dv_tv"]) <= 1e-9 * m["v_peak"] and abs(m["v_end"]) <= 1e-9 * m["v_peak"]
    for k in ("v_peak", "a_peak", "overshoot"):  # the values reported are the real ones
        assert d.values[k] == pytest.approx(m[k], rel=1e-6, abs=1e-12 * span(b))
    if math.isfinite(goals.j_max):
        assert d.values["j_peak"] == pytest.approx(m["j_peak"], rel=1e-6)


def test_reported_peak_jerk_is_the_real_one():
    # free times drive t_v towards 1 and n_v towards 1: a jerk spike within ~t_v ln n_v of t = 0
    # (once reported 57172 from uniform samples, true 203450). Reference: brute force on 200,001
    # uniform plus 20,001 geometric samples of [0, t_v], independent of the metrics' grid.
    goals = Goals(continuity="C1", rest="v", no_overshoot=True, minimize="t_s", **loose_limits())
    d = design(MONO, goals, seed=0, population=8, generations=20)
    b = solve_batch({k: np.array([float(d.best[k])]) for k in KEYS})
    t_v = d.best["t_v"]
    t = np.unique(np.concatenate([np.linspace(0.0, t_v, 200_001),
                                  np.geomspace(1e-9 * t_v, t_v, 20_001)]))
    j = b.profiles(t[None, :], "left")[3, 0]
    side2 = fine_metrics(d.best)["j_peak_2"]
    dense = max(float(np.max(np.abs(j))), side2)
    assert d.values["j_peak"] >= dense * (1 - 1e-9)
    assert d.values["j_peak"] <= dense * (1 + 1e-3)


@pytest.mark.parametrize("seed", [0, 3])
def test_polish_batched_ahead_takes_the_path_of_one_batch_per_round(seed):
    # the rounds evaluated ahead (assuming the ones before them fail) must not change the path:
    # the same point, bit for bit, as one batch per round, in fewer batches
    goals = Goals(continuity="C1", rest="v")
    decode_x, _, _, names, bounds = prepare(FIG8, goals)
    box = np.array(bounds, float).T
    batches = []

    def run(X):
        batches.append(X.shape[0])
        values, G = evaluate(decode_x(X), goals, margin=SEARCH_MARGIN)
        return np.where(np.isfinite(values["j_peak"]), values["j_peak"], np.inf), G

    x0 = box[0] + np.array([0.3, 0.6]) * (box[1] - box[0])
    f0 = run(x0[None, :])[0][0]
    out = {}
    for ahead in (1, 3, 4, 9):
        batches.clear()
        out[ahead] = _polish(run, x0, f0, box, seed, ahead=ahead), len(batches)
    for ahead in (3, 4, 9):
        assert np.array_equal(out[ahead][0], out[1][0])
        assert out[ahead][1] < out[1][1]
    assert run(out[1][0][None, :])[0][0] < f0


def test_an_impossible_goal_set_is_infeasible_with_the_closest_design():
    # 30 -> 180 -> 120: the via point is an interior maximum; a C1 curve passes it with the end
    # term's nonzero velocity, so it rises above 180 just before t_v.
    goals = Goals(continuity="C1", no_overshoot=True)
    d = design(FIG8, goals, population=5, generations=10)
    assert d.status == "infeasible"
    assert "overshoot" in d.message and "\n" not in d.message
    assert d.values["overshoot"] > 1e-9 * span(FIG8)
    assert in_domain(d.best) == []
    passes_waypoints(d.best)
    m = fine_metrics(d.best)
    assert np.isfinite(m["j_peak"]) and abs(m["dv_tv"]) <= 1e-9 * m["v_peak"]  # still C1
    assert m["overshoot"] == pytest.approx(d.values["overshoot"], rel=1e-3)


@pytest.mark.parametrize("t_v", [0.6, 1.0])
def test_c1_before_one_second_is_infeasible_and_says_why(t_v):
    d = design({**FIG8, "t_v": t_v}, Goals(continuity="C1"), population=5, generations=5)
    assert d.status == "infeasible"
    assert "needs t_v > 1" in d.message and "\n" not in d.message
    assert in_domain(d.best) == []
    passes_waypoints(d.best)


@st.composite
def any_design_problem(draw):
    """Any valid problem (times from 0.05 s, waypoints possibly equal) and any goal set."""
    q0 = draw(positions)
    via = q0 + draw(st.sampled_from([-1, 0, 1])) * draw(st.floats(0.0, 500.0))
    final = via + draw(st.sampled_from([-1, 0, 1])) * draw(st.floats(0.0, 500.0))
    q0, via, final = resolvable(q0, via, final)  # moves inside the numerical domain
    t_v = draw(st.floats(0.05, 6.0))
    t_s = t_v * draw(st.floats(1.05, 6.0))
    goals = Goals(continuity=draw(st.sampled_from(tuple(CONTINUITY.values()))),
                  rest=draw(st.sampled_from(tuple(REST.values()))), no_overshoot=draw(st.booleans()),
                  minimize=draw(st.sampled_from(["j_peak", "a_peak", "da_tv"])))
    return dict(q0=q0, via=via, final=final, t_v=t_v, t_s=t_s), goals


@settings(max_examples=25, deadline=None)
@given(any_design_problem())
def test_any_problem_gets_a_valid_design_and_an_honest_status(case):
    # across the domain (t_v < 1 where C1/C2 cannot hold, equal waypoints, any goals): the
    # design is a valid trajectory through the waypoints, and "optimal" means every goal holds
    problem, goals = case
    d = design(problem, goals, population=5, generations=8)
    assert d.status in ("optimal", "infeasible")
    assert (d.status == "infeasible") == bool(d.message)
    assert "\n" not in d.message
    assert in_domain(d.best) == []
    passes_waypoints(d.best, rel=1e-8)
    m = fine_metrics(d.best)
    if d.status == "optimal":
        level = {"C0": 0, "C1": 1, "C2": 2}[goals.continuity]
        vscale = max(1.0, m["v_peak"])
        if level >= 1:
            assert abs(m["dv_tv"]) <= 1e-7 * vscale
        if level == 2:
            assert abs(m["da_tv"]) <= 1e-6 * max(1.0, m["a_peak"])
        if goals.rest != "none":
            assert abs(m["v_end"]) <= 1e-7 * vscale
        if goals.no_overshoot:
            assert m["overshoot"] <= 1e-6 * max(1.0, span(problem))
    else:
        relaxed = (goals.continuity != "C0" and problem["t_v"] <= 1.003) or \
                  (goals.rest != "none" and problem["t_s"] <= 1.003)
        assert relaxed or goals.no_overshoot, d.message


# ---------------------------------------------------------------- 4. non-dominated sets


def dominates(x, y) -> bool:
    return bool(np.all(x <= y) and np.any(x < y))


@st.composite
def objective_arrays(draw):
    k = draw(st.integers(1, 3))
    K = draw(st.integers(0, 25))
    values = st.one_of(st.sampled_from([0.0, 1.0, 2.0, 3.0, math.nan]),
                       st.floats(-1e3, 1e3, allow_nan=False))
    F = draw(arrays(float, (K, k), elements=values))
    if K and draw(st.booleans()):  # exact repeats of a row
        F = np.vstack([F, F[draw(st.lists(st.integers(0, K - 1), max_size=5))]])
    return F


@settings(max_examples=300, deadline=None)
@given(objective_arrays())
def test_non_dominated_keeps_exactly_the_non_dominated_rows(F):
    keep = non_dominated(F)
    assert keep.dtype == bool and keep.shape == (F.shape[0],)
    nan = np.isnan(F).any(axis=1)
    assert not np.any(keep & nan)
    for i in np.flatnonzero(keep):
        assert not any(dominates(F[j], F[i]) for j in range(F.shape[0]))
    kept = F[keep]
    assert len({tuple(r) for r in kept}) == len(kept)  # one of each repeated row
    for i in np.flatnonzero(~keep & ~nan):
        assert any(dominates(r, F[i]) or np.array_equal(r, F[i]) for r in kept)
    for i in np.flatnonzero(keep):  # of repeated rows the first is kept
        assert not any(np.array_equal(F[j], F[i]) for j in range(i))


def test_pareto_front_is_feasible_non_dominated_and_sorted():
    goals = Goals(continuity="C1", pareto=("overshoot", "j_peak"))
    d = pareto_front(FIG8, goals, size=12, generations=8, seed=3)
    assert d.status == "optimal"
    f = d.front
    assert f is not None and 1 <= len(f) <= 12
    F = f[["overshoot", "j_peak"]].to_numpy()
    assert np.all(np.isfinite(F))
    assert np.all(f["violation"].to_numpy() == 0)
    assert np.all(np.diff(F[:, 0]) >= 0)
    for i in range(len(F)):
        assert not any(dominates(F[j], F[i]) for j in range(len(F)) if j != i)
    # every point is a C1 trajectory through the waypoints with the values the front claims
    p = {k: f[k].to_numpy(float) for k in KEYS}
    for i in range(len(f)):
        assert in_domain(p, i) == []
    v, _ = evaluate(p, goals)
    assert np.array_equal(v["overshoot"], F[:, 0]) and np.array_equal(v["j_peak"], F[:, 1])
    assert np.all(np.abs(v["dv_tv"]) <= 1e-9 * v["v_peak"])
    assert d.best == {k: float(f[k].iloc[0]) for k in KEYS}


# ---------------------------------------------------------------- 5. multi-joint motions


PANDA_WAYPOINTS = dict(q0=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
                       via=[0.5, -0.3, 0.3, -1.8, 0.2, 1.9, 1.2],
                       final=[1.0, 0.2, 0.5, -1.5, -0.3, 2.2, 0.5])


def check_motion(m, robot, waypoints, t_v, t_s):
    assert m.status == "optimal", m.message
    assert m.t_v / m.t_s == pytest.approx(t_v / t_s, rel=1e-12)
    assert len(m.joints) == robot.dof
    for j, d in enumerate(m.joints):
        b = d.best
        assert d.status == "optimal", (j, d.message)
        assert (b["q0"], b["via"], b["final"]) == tuple(waypoints[k][j] for k in
                                                         ("q0", "via", "final"))
        assert b["t_v"] == pytest.approx(m.t_v, rel=1e-12)
        assert b["t_s"] == pytest.approx(m.t_s, rel=1e-12)
        assert in_domain(b) == []
        passes_waypoints(b)
        mm = fine_metrics(b)
        assert mm["v_peak"] <= robot.v_max[j] * (1 + 1e-6), j
        assert mm["a_peak"] <= robot.a_max[j] * (1 + 1e-6), j
        assert mm["j_peak"] <= robot.j_max[j] * (1 + 1e-6), j
        assert robot.q_min[j] <= mm["q_min"] and mm["q_max"] <= robot.q_max[j], j
    tp = m.toppra
    assert tp.status == "ok"
    assert 0 < tp.duration <= m.t_s
    assert m.lower_bound <= tp.duration * (1 + 1e-6)


def test_motion_at_fixed_times_with_a_joint_that_does_not_move():
    robot = load_robot("panda")
    w = copy.deepcopy(PANDA_WAYPOINTS)
    w["via"][2] = w["final"][2] = w["q0"][2]  # panda_joint3 stays put
    m = design_motion(w, 1.5, 3.0, robot, continuity="C1", rest="v", minimize="j_peak",
                      population=5, generations=5)
    assert (m.t_v, m.t_s, m.slowest) == (1.5, 3.0, None)
    check_motion(m, robot, w, 1.5, 3.0)
    still = fine_metrics(m.joints[2].best)
    assert still["v_peak"] == 0 and still["q_min"] == still["q_max"] == w["q0"][2]


def test_motion_shortest_shared_duration():
    robot = load_robot("panda")
    m = design_motion(PANDA_WAYPOINTS, 1.5, 3.0, robot, continuity="C1", rest="v",
                      minimize="t_s", population=5, generations=5)
    check_motion(m, robot, PANDA_WAYPOINTS, 1.5, 3.0)
    assert m.slowest is not None and 0 <= m.slowest < robot.dof
    assert m.t_s < 3.0  # the Panda's limits allow a faster motion than the study's guess
    # the slowest joint's own shortest t_s is the motion's: that joint is on one of its limits
    j = m.slowest
    slow = fine_metrics(m.joints[j].best)
    assert max(slow["v_peak"] / robot.v_max[j], slow["a_peak"] / robot.a_max[j],
               slow["j_peak"] / robot.j_max[j]) > 0.9


def test_motion_joints_designed_side_by_side_equal_one_process_and_a_runners_worker():
    """Joints designed in forked processes (the default on a machine with several cores) give
    the designs of one process; in a process multiprocessing started (a runner's worker) the
    default designs them in that process itself."""
    robot = load_robot("panda")
    opts = dict(continuity="C1", rest="v", minimize="t_s", population=5, generations=5)
    alone = design_motion(PANDA_WAYPOINTS, 1.5, 3.0, robot, workers=1, **opts)
    forked = design_motion(PANDA_WAYPOINTS, 1.5, 3.0, robot, workers=2, **opts)
    assert forked.t_s == alone.t_s
    assert [d.best for d in forked.joints] == [d.best for d in alone.joints]
    with multiprocessing.get_context("fork").Pool(1) as pool:  # a child: no pool of its own
        pids = pool.apply(_design_pids, (PANDA_WAYPOINTS, robot, opts))
        assert len(pids) == 1
        # asked for workers in a daemonic child, which may not start processes: in itself
        pids = pool.apply(_design_pids, (PANDA_WAYPOINTS, robot, {**opts, "workers": 2}))
        assert len(pids) == 1


def _design_pids(waypoints, robot, opts):
    """The processes that designed the joints of a motion called in this process."""
    import os

    from pipeline.design import motion

    seen, original = set(), motion.design

    def spy(*a, **k):
        seen.add(os.getpid())
        return original(*a, **k)

    motion.design = spy
    try:
        design_motion(waypoints, 1.5, 3.0, robot, **opts)
    finally:
        motion.design = original
    return seen


# ---------------------------------------------------------------- 6. study parsing


def design_study() -> dict:
    return {"name": "d", "inputs": dict(FIG8),
            "design": {"continuity": ["C0", "C1"], "pareto": ["overshoot", "j_peak"],
                       "front_size": 8, "generations": 5}}


def robot_study() -> dict:
    return {"name": "r", "robot": "panda", "inputs": {"t_v": 1.5, "t_s": 3.0},
            "joints": copy.deepcopy(PANDA_WAYPOINTS),
            "design": {"continuity": "C1", "rest": "v", "minimize": ["t_s", "j_peak"]}}


def only_problem(data) -> str:
    with pytest.raises(StudyError) as info:
        parse_study(data)
    lines = info.value.problems
    assert len(lines) == 1, lines
    assert re.match(LINE, lines[0]), lines[0]
    return lines[0]


def test_design_studies_expand_with_design_columns():
    s = parse_study(design_study())
    assert s.design is not None and s.robot is None
    assert s.axes == [("design.continuity", 2)]
    c = s.cases()
    assert list(c["design_continuity"]) == ["C0", "C1"]
    assert set(c["design_pareto"]) == {"overshoot,j_peak"}
    assert list(c["design_front_size"]) == [8, 8] and list(c["design_generations"]) == [5, 5]
    for k in ("n", "a", "n_v", "a_v"):  # designed, not given
        assert c[k].isna().all()
    assert c["case_id"].is_unique
    assert all(case_id(r) == r["case_id"] for _, r in c.iterrows())
    assert "design" in s.describe()
    # the goals enter the ids: the same inputs without [design] are another case
    plain = parse_study({"name": "p", "inputs": {**FIG8, **FIG8_SHAPES}})
    assert not set(plain.cases()["case_id"]) & set(c["case_id"])

    r = parse_study(robot_study())
    assert r.robot["robot"] == "panda" and r.axes == [("design.minimize", 2)]
    rc = r.cases()
    assert list(rc["design_minimize"]) == ["t_s", "j_peak"]
    assert rc["q0"].isna().all() and rc["joints"].str.contains("panda_joint7").all()
    for f in ("design-article.toml", "design-limits.toml", "panda-via.toml"):
        study = load_study(STUDIES / f)
        assert study.design is not None and len(study.cases()) == study.size
    # every goal value can be written out, "none" included (it is not a missing value here)
    d = design_study()
    d["design"].update(rest=["none", "v", "va"], continuity="C2")
    c = parse_study(d).cases()
    assert list(c["design_rest"]) == ["none", "v", "va"]
    d["design"].update(rest="none")
    assert set(parse_study(d).cases()["design_rest"]) == {"none"}


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d["design"].update(pareto=[]), "design.pareto", ["(got 0)"]),
    (lambda d: (d["design"].pop("pareto"), d["design"].update(minimize="jpeak")),
     "design.minimize",
     ['"jpeak"', 'did you mean "j_peak"']),
    (lambda d: d["design"].update(pareto=["j_peek", "overshoot"]), "design.pareto",
     ['"j_peek"', 'did you mean "j_peak"']),
    (lambda d: d["design"].update(pareto=["j_peak"]), "design.pareto",
     ["two or three", "got 1"]),
    (lambda d: d.update(design={"minimize": "t_s"}), "design.minimize",
     ['"t_s"', "needs a limit"]),
    (lambda d: d.update(limits={"v_max": 100.0, "a_max": 1000.0}), "limits", ["[design]"]),
    (lambda d: d["design"].update(colour=1), "design.colour", ["unknown key"]),
    (lambda d: d["design"].update(front_size=2), "design.front_size", ["at least 4"]),
])
def test_bad_design_studies(change, key, words):
    _one_line_about(design_study(), change, key, words)


def _one_line_about(d, change, key, words):
    """The study ``d`` changed by ``change`` fails with one line naming ``key`` once."""
    change(d)
    line = only_problem(d)
    assert line.startswith(f"study.toml: {key}: "), line
    assert line.count(key + ":") == 1, line
    for w in words:
        assert w in line, line


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d["joints"]["via"].__setitem__(3, 0.5), "joints.via",
     ["panda_joint4", "0.5", "-3.0718", "-0.0698"]),
    (lambda d: d["joints"].update(q0=d["joints"]["q0"][:6]), "joints.q0",
     ["7 positions", "of 6"]),
    (lambda d: d["design"].update(v_max=1.0), "design.v_max", ["robot file"]),
    (lambda d: d.update(robot="nosuchrobot"), "robot", ["unknown robot", "panda"]),
    (lambda d: d["inputs"].update(q0=0.0), "inputs.q0", ["[joints]"]),
    (lambda d: d["inputs"].update(n=2.0), "inputs.n", ["designed per joint"]),
])
def test_bad_robot_studies(change, key, words):
    _one_line_about(robot_study(), change, key, words)


#: Case ids of studies/fig8-shape-map.toml computed with the code before design studies
#: (commit eff1a6d): sha256 of the newline-joined ids, first and last id.  Its log axis over n
#: is computed by the C library's pow since the 2026-12-23 session: numpy's geomspace gave other
#: last bits on AVX-512 machines (the digest pinned before, 9a289600dc972766, was one of those).
FIG8_MAP_IDS = ("81e7c2db0bfdcbed", "b395504aa018047d", "0da2374204a576d3")


def test_non_design_case_ids_are_unchanged():
    s = load_study(STUDIES / "fig8-shape-map.toml")
    assert s.design is None and s.robot is None
    c = s.cases()
    assert not any(col.startswith("design_") for col in c.columns) and "robot" not in c
    assert all(case_id(r) == r["case_id"] for _, r in c.iterrows())
    ids = c["case_id"].tolist()
    digest = hashlib.sha256("\n".join(ids).encode()).hexdigest()[:16]
    assert (digest, ids[0], ids[-1]) == FIG8_MAP_IDS


# ---------------------------------------------------------------- 7. expand_designs in a chunk


def test_solve_chunk_expands_a_design_problem_into_reference_design_and_front():
    d = {"name": "tiny", "inputs": {**FIG8, **FIG8_SHAPES},
         "design": {"continuity": "C1", "pareto": ["overshoot", "j_peak"], "front_size": 8,
                    "generations": 5}}
    study = parse_study(d)
    assert study.kind == "design"
    cases = study.cases()
    assert len(cases) == 1
    pid = cases["case_id"].iloc[0]
    rows = solve_chunk(cases, {}, kind=study.kind)
    assert set(rows["problem_id"]) == {pid}
    roles = rows["role"].tolist()
    assert roles[:2] == ["reference", "design"] and set(roles[2:]) == {"front"}
    assert roles.count("reference") == 1 and roles.count("design") == 1
    assert 1 <= roles.count("front") <= 8
    assert (rows["status"] == "exact").all()
    assert rows["case_id"].is_unique
    ref = rows.iloc[0]
    assert ref["case_id"] == f"{pid}-ref"
    assert {k: ref[k] for k in FIG8_SHAPES} == FIG8_SHAPES
    front = rows[rows["role"] == "front"]
    assert front["front_index"].tolist() == list(range(len(front)))
    assert (front["design_status"] == "optimal").all()
    value = front["design_value"].to_numpy()  # the first objective, as searched: sorted
    assert np.all(np.diff(value) >= 0)
    assert value == pytest.approx(front["overshoot"].to_numpy(), rel=1e-3, abs=1e-9 * span(FIG8))
    best = rows.iloc[1]
    assert best["design_status"] == "optimal" and best["a_v_rule"] == "c1"
    for _, r in rows.iloc[1:].iterrows():  # designed rows are C1 at t_v, as the goals say
        assert abs(r["dv_tv"]) <= 1e-9 * r["v_peak"]
        assert r["a_v"] == shapes.c1_a_v(r["t_v"], r["n_v"])

    # one objective and no shapes given: no reference row, no front
    single = {"name": "tiny", "inputs": dict(FIG8), "design": {"continuity": "C2", "rest": "va"}}
    cases = parse_study(single).cases()
    rows = solve_chunk(cases, {}, kind="design")
    assert rows["role"].tolist() == ["design"]
    assert rows["problem_id"].tolist() == cases["case_id"].tolist()
    assert rows["status"].tolist() == ["exact"] and rows["design_status"].tolist() == ["optimal"]
    assert (rows["n_v"].iloc[0], rows["a_v"].iloc[0]) == shapes.c2_via_shape(FIG8["t_v"])
    assert (rows["n"].iloc[0], rows["a"].iloc[0]) == shapes.rest2_shape(FIG8["t_s"])
    assert rows["continuity"].tolist() == ["C2"]


def test_a_robot_file_next_to_the_study_is_found_from_any_directory(tmp_path, monkeypatch):
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "myarm.toml").write_text(
        (ROBOTS_DIR / "panda.toml").read_text())
    w = PANDA_WAYPOINTS
    (tmp_path / "study.toml").write_text(
        'name = "r"\nrobot = "arms/myarm.toml"\n[inputs]\nt_v = 1.5\nt_s = 3.0\n[joints]\n'
        + "".join(f"{k} = {list(map(float, w[k]))}\n" for k in ("q0", "via", "final"))
        + '[design]\ncontinuity = "C1"\n')
    monkeypatch.chdir("/")
    s = load_study(tmp_path / "study.toml")
    assert s.robot["robot"] == str((tmp_path / "arms" / "myarm.toml").resolve())
    assert load_robot(s.cases()["robot"].iloc[0]).dof == 7


@pytest.mark.parametrize("problem, options, where", [
    ({**FIG8, "via": None}, {}, "via = None"),
    ({**FIG8, "t_v": float("nan")}, {}, "t_v = nan"),
    ({**FIG8, "t_v": 4.0}, {}, "t_v = 4"),
    (FIG8, {"population": 0}, "population = 0: an integer >= 5"),
    (FIG8, {"generations": 0}, "generations = 0: an integer >= 1"),
    (FIG8, {"seed": -1}, "seed = -1: an integer >= 0"),
    (FIG8, {"population": 7.5}, "population = 7.5"),
])
def test_bad_design_problems_and_options_are_one_line_design_errors(problem, options, where):
    from pipeline.errors import DesignError

    with pytest.raises(DesignError) as err:
        design(problem, Goals(continuity="C1"), **options)
    assert where in str(err.value) and len(err.value.lines()) == 1
    with pytest.raises(DesignError, match="continuity"):
        Goals(continuity="C3")
