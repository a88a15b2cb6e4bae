"""The baselines through k via points (docs/model.md, "13.x Baselines through k via points"):
Williams' degree 5 + k polynomial against its conditions and an independent 30-digit solve,
ruckig chained through every waypoint (real solves) against the stop at each and an independent
multi-start search, toppra against the exact optimum on random k-via paths, k = 1 given as
lists equal to the one-via path exactly, and the shipped study end to end."""

import math
from dataclasses import replace

import mpmath as mp
import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize

from pipeline import recording as R
from pipeline import solve_batch
from pipeline.baselines import BASELINES, baseline_cases
from pipeline.baselines.jerk import ruckig_free_via, ruckig_through_waypoints
from pipeline.baselines.jerk_waypoints import ruckig_free_waypoints, ruckig_velocity_waypoints
from pipeline.baselines.optimum import path_optimal_duration
from pipeline.baselines.result import TRUSTED
from pipeline.baselines.toppra_path import CERT_RTOL, retime_path
from pipeline.baselines.williams import polynomial_profile, williams_coefficients, williams_through
from pipeline.core.domain import INPUTS
from pipeline.core.paths import case_path
from pipeline.paper import FIGURES
from tests.baselines.test_ruckig import BruteForce
from tests.core.test_via_points import as_batch, multi_cases
from tests.support.runs import ROOT, run_cli

# --- Williams: degree 5 + k ------------------------------------------------------------------


def _williams(c):
    """``(coefficients, center)`` of a case of :func:`multi_cases` (one case, arrays of one)."""
    return williams_through([c["q0"]], [c["via"]], [c["final"]], [c["t_v"]], [c["t_s"]])


@settings(max_examples=150, deadline=None)
@given(multi_cases(k=st.sampled_from([2, 3, 5])))
def test_williams_through_k_via_points_meets_its_6_plus_k_conditions(c):
    coef, center = _williams(c)
    k, ts = len(c["via"]), c["t_s"]
    assert coef.shape == (1, 6 + k) and center[0] == ts / 2
    W = max(1.0, abs(c["q0"]), abs(c["final"]), *map(abs, c["via"]))
    t = np.array([[0.0, *c["t_v"], ts]]) - center[:, None]
    Y = polynomial_profile(coef, t, order=2)[:, 0]
    np.testing.assert_allclose(Y[0], [c["q0"], *c["via"], c["final"]], rtol=0, atol=1e-9 * W)
    # at rest at both ends: velocity and acceleration in units of W / t_s, W / t_s^2
    np.testing.assert_allclose(Y[1][[0, -1]] * ts, 0.0, atol=1e-9 * W)
    np.testing.assert_allclose(Y[2][[0, -1]] * ts**2, 0.0, atol=1e-9 * W)


def _mp_williams(c):
    """Independent reference: the full (6 + k) x (6 + k) monomial system in t, by 30-digit LU."""
    mp.mp.dps = 30
    k, m = len(c["via"]), 6 + len(c["via"])

    def row(t, d):
        return [mp.mpf(0) if j < d else mp.factorial(j) / mp.factorial(j - d) * mp.mpf(t) ** (j - d)
                for j in range(m)]

    A = [row(0, 0), row(0, 1), row(0, 2), *(row(t, 0) for t in c["t_v"]),
         row(c["t_s"], 0), row(c["t_s"], 1), row(c["t_s"], 2)]
    b = [c["q0"], 0, 0, *c["via"], c["final"], 0, 0]
    assert len(A) == m == 6 + k
    return mp.lu_solve(mp.matrix(A), mp.matrix([mp.mpf(x) for x in b]))


@pytest.mark.parametrize("k", [2, 3, 5])
def test_williams_through_k_via_points_equals_a_30_digit_solve_of_the_full_system(k):
    rng = np.random.default_rng(k)
    for _ in range(4):
        ts = float(rng.uniform(0.5, 12.0))
        gaps = rng.uniform(0.2, 1.0, k + 1)
        c = dict(q0=float(rng.uniform(-360, 360)), final=float(rng.uniform(-360, 360)), t_s=ts,
                 via=list(rng.uniform(-360, 360, k)), t_v=list(ts * np.cumsum(gaps)[:-1] / gaps.sum()))
        ref = _mp_williams(c)
        coef, center = _williams(c)
        t = np.linspace(0.0, ts, 41)
        exact = [float(sum(a * mp.mpf(x) ** k for k, a in enumerate(ref))) for x in t]  # 30 digits
        got = polynomial_profile(coef, (t - center[0])[None], order=0)[0, 0]
        W = max(abs(c["q0"]), abs(c["final"]), *map(abs, c["via"]))
        np.testing.assert_allclose(got, exact, rtol=0, atol=1e-10 * W)


def test_a_second_via_point_on_the_one_via_polynomial_gives_the_one_via_polynomial_back():
    """The degree-7 polynomial through a point of Williams' sixth-order one is that one: the
    6 + k conditions have one solution (checked on Figure 8's waypoints)."""
    c1 = williams_coefficients(30.0, 180.0, 120.0, 1.5, 3.0)
    q22 = polynomial_profile(c1[None], np.array([[2.2]]), order=0)[0, 0, 0]
    c2, center = williams_through([30.0], [[180.0, q22]], [120.0], [[1.5, 2.2]], [3.0])
    t = np.linspace(0.0, 3.0, 61)
    np.testing.assert_allclose(polynomial_profile(c2, (t - center[0])[None])[:, 0],
                               polynomial_profile(c1[None], t[None])[:, 0], rtol=0, atol=1e-8)
    assert abs(c2[0, 7]) < 1e-10


# --- ruckig chained through every waypoint -----------------------------------------------------

positions = st.integers(-300_000, 300_000).map(lambda k: k / 1000)  # millidegrees (test_ruckig)


@st.composite
def chains(draw, k=st.sampled_from([2, 3, 5])):
    k = draw(k)
    pts = [draw(positions) for _ in range(k + 2)]
    return pts, (draw(st.floats(1.0, 1000.0)), draw(st.floats(1.0, 5000.0)), draw(st.floats(10.0, 1e5)))


@settings(max_examples=25, deadline=None)
@given(chains())
def test_ruckig_chained_through_k_waypoints_passes_each_within_the_limits_and_beats_the_stop(case):
    pts, lim = case
    stop = ruckig_through_waypoints(pts, *lim)
    velocity = ruckig_velocity_waypoints(pts, *lim)
    free = ruckig_free_waypoints(pts, *lim)
    assert stop.ok and velocity.ok and free.ok, (stop.status, velocity.status, free.status)
    assert free.duration <= velocity.duration <= stop.duration
    W = max(map(abs, pts))
    for r in (stop, velocity, free):
        k = len(pts) - 2
        assert len(r.via_times) == k and np.all(np.diff([0.0, *r.via_times, r.duration]) >= 0)
        # every waypoint is reached with the chosen state, from both sides (ruckig's precision)
        for sg, q, v, a in zip(r._segments[:-1], pts[1:-1], r.via_velocities, r.via_accelerations,
                               strict=True):
            np.testing.assert_allclose([sg.p[-1], sg.v[-1], sg.a[-1]], [q, v, a], rtol=0,
                                       atol=1e-8 * max(W, 1.0))
        Y = r.evaluate(np.array([0.0, *r.via_times, r.duration]))
        np.testing.assert_allclose(Y[0], pts, rtol=0, atol=1e-8 * max(W, 1.0))
        np.testing.assert_allclose(Y[1][[0, -1]], 0.0, atol=1e-8 * lim[0])
        t = np.linspace(0.0, r.duration, 4001)
        Y = r.evaluate(t)
        for d in range(3):
            assert np.abs(Y[d + 1]).max() <= lim[d] * (1 + 1e-9)


class Reference:
    """Independent: Nelder-Mead from many random starts over every via state that keeps the
    limits (|a| <= a_lim, |v| <= v_max - a^2 / (2 j_max), as coordinates in [-1, 1]^2 each),
    the legs solved by test_ruckig's own brute-force solver."""

    def __init__(self, pts, lim):
        self.pts, self.lim, self.k = pts, lim, len(pts) - 2
        self.solver = BruteForce(*pts[:3], *lim)
        self.a_lim = min(lim[1], math.sqrt(2 * lim[2] * lim[0])) * (1 - 1e-9)

    def total(self, x):
        x = np.clip(x, -1, 1)
        a = self.a_lim * x[self.k:]
        v = (self.lim[0] - a * a / (2 * self.lim[2])) * (1 - 1e-9) * x[: self.k]
        states = [(0.0, 0.0), *zip(v, a, strict=True), (0.0, 0.0)]
        return sum(self.solver.leg(([p0], [s0[0]], [s0[1]]), ([p1], [s1[0]], [s1[1]]))
                   for p0, p1, s0, s1 in zip(self.pts, self.pts[1:], states, states[1:], strict=False))

    def minimum(self, rng, starts=12):
        best = math.inf
        for _ in range(starts):
            r = minimize(self.total, rng.uniform(-1, 1, 2 * self.k), method="Nelder-Mead",
                         bounds=[(-1, 1)] * (2 * self.k),
                         options=dict(xatol=1e-9, fatol=1e-13, maxfev=4000))
            best = min(best, r.fun)
        return best


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_chained_via_states_are_no_worse_than_an_independent_multi_start_search(seed):
    rng = np.random.default_rng(seed)
    k = (2, 3, 3)[seed]
    pts = [float(x) for x in np.round(rng.uniform(-200, 200, k + 2), 3)]
    lim = (float(rng.uniform(50, 500)), float(rng.uniform(100, 3000)), float(rng.uniform(1e3, 5e4)))
    free = ruckig_free_waypoints(pts, *lim)
    assert free.duration <= Reference(pts, lim).minimum(rng) * (1 + 1e-4)


def test_one_via_point_is_the_one_via_search_and_no_jerk_limit_searches_velocities_only():
    fig8 = (30.0, 180.0, 120.0, 283.3, 1500.0, 9000.0)
    a, b = ruckig_free_waypoints(list(fig8[:3]), *fig8[3:]), ruckig_free_via(*fig8)
    assert replace(a, solve_time=0.0) == replace(b, solve_time=0.0)
    pts = [0.0, 40.0, 100.0, 80.0, 20.0]
    free, velocity = (f(pts, 200.0, 500.0, math.inf)
                      for f in (ruckig_free_waypoints, ruckig_velocity_waypoints))
    assert free.duration == velocity.duration and set(free.via_accelerations) == {0.0}


def test_a_bad_chain_is_a_status():
    assert ruckig_through_waypoints([0.0, 1.0, 2.0, 3.0], 1.0, 1.0, 1.0, [0.0]).status.startswith(
        "error: 4 positions need 2 via states")
    assert ruckig_free_waypoints([0.0, math.nan, 1.0, 2.0], 1.0, 1.0, 1.0).status.startswith(
        "error: positions must be finite")


# --- toppra and the exact optimum on random k-via paths ----------------------------------------

@settings(max_examples=12, deadline=None)
@given(st.lists(multi_cases(k=3), min_size=1, max_size=1))
def test_toppra_on_a_k_via_homotopy_path_is_within_its_tolerance_of_the_exact_optimum(cases):
    b = solve_batch(as_batch(cases))
    m = b.metrics()
    s, q, dq = case_path(b, 0)
    v, a = float(m["v_peak"][0]), float(m["a_peak"][0])
    assume(v > 0)  # every waypoint equal: no motion
    opt = path_optimal_duration(q, v, a, dq_ds=dq, s=s)
    res = retime_path(s, q, dq, v, a)
    assert res.status in TRUSTED, res.status
    assert abs(res.duration / opt - 1) <= CERT_RTOL


# --- k = 1 as lists is the one-via path, exactly -----------------------------------------------

def _paper_cases(as_lists: bool):
    """Figures 2-9 under their own peaks, and Figure 8 in limits-first mode, as baseline cases:
    the via inputs scalars, or (``as_lists``) lists of one as a [via_points] study gives them."""
    figs = [*FIGURES.values(), FIGURES["fig8"]]
    rows = pd.DataFrame({k: [f[k] for f in figs] for k in INPUTS})
    rows["samples"] = 51
    inputs = {k: rows[k].to_numpy(float) for k in INPUTS}
    peaks = solve_batch(dict(inputs)).metrics()
    if as_lists:
        inputs.update({k: inputs[k][:, None] for k in ("via", "t_v", "n_v", "a_v")})
        rows[["via", "t_v", "n_v", "a_v"]] = np.nan
    limits = np.zeros(len(rows), bool)
    limits[-1] = True
    for k, x in (("v_max", 250.0), ("a_max", 900.0), ("j_max", 9000.0)):
        rows[k] = np.where(limits, x, np.nan)
    return baseline_cases(rows, solve_batch(inputs), peaks, limits)


def test_one_via_point_given_as_lists_equals_the_one_via_baselines_exactly():
    scalar, lists = _paper_cases(False), _paper_cases(True)
    assert lists[0].batch.multi and not scalar[0].batch.multi
    for name, method in BASELINES.items():
        for a, b in zip(method.results(scalar), method.results(lists), strict=True):
            assert (a.status, a.duration) == (b.status, b.duration), name
            assert a.via_time == b.via_time or (math.isnan(a.via_time) and math.isnan(b.via_time))
            assert {k: x for k, x in a.extras.items() if k != "solve_time"} == \
                {k: x for k, x in b.extras.items() if k != "solve_time"}, name
            if a.ok and method.profile:
                t = a.sample_times(51)
                assert np.array_equal(t, b.sample_times(51)), name
                assert np.array_equal(a.evaluate(t), b.evaluate(t)), name


# --- the shipped study end to end --------------------------------------------------------------

STUDY = ROOT / "studies" / "multi-via.toml"
K = 3


@pytest.mark.slow
def test_the_shipped_multi_via_study_runs_every_baseline_through_the_3_via_points(tmp_path):
    run = run_cli("run", STUDY, "--data", tmp_path / "run", "--workers", "1")
    assert run.returncode == 0, run.stderr
    rows = pd.read_parquet(tmp_path / "run" / "results.parquet")
    names = ("williams", "toppra_path", "toppra_waypoints", "optimal_path", "ruckig")
    for name in names:
        assert (rows[f"{name}_status"].isin(TRUSTED)).all(), (name, set(rows[f"{name}_status"]))
        np.testing.assert_allclose(rows[f"{name}_ratio"], rows["t_s"] / rows[f"{name}_duration"])
    assert (rows["williams_ratio"] == 1.0).all()
    # jerk-limited is never faster than the acceleration-limited optimum along the same waypoints
    assert (rows["ruckig_duration"] >= rows["toppra_waypoints_duration"] * (1 - CERT_RTOL)).all()
    # under the homotopy's own peaks
    assert (rows["ruckig_v_peak"] <= rows["v_peak"] * (1 + 1e-9)).all()
    assert (rows["ruckig_j_peak"] <= rows["j_peak"] * (1 + 1e-9)).all()
    rec = R.read_recording(sorted((tmp_path / "run" / "recordings").glob("*.rrd")))
    assert set(names) - {"optimal_path"} <= set(rec["method"])
    pos = rec[(rec["quantity"] == "position") & (rec["method"] == "williams")]
    for r in rows.to_dict("records"):
        p = pos[pos["case_id"] == r["case_id"]]
        for j in range(K):  # Williams is sampled at every t_j, where it passes via_j (float32)
            at = p[p["index"] == round(r[f"t_v_{j}"] * 1e9)]
            assert len(at) >= 1
            np.testing.assert_allclose(at["value"], r[f"via_{j}"], rtol=1e-6)


# --- ruckig multi-DOF through k via poses (robot studies) ---------------------------------------

PANDA = (np.array([2.175] * 4 + [2.61] * 3), np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]),
         np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]))


@pytest.mark.parametrize("k", [2, 3])
def test_ruckig_joints_through_k_via_poses_passes_them_together_within_the_limits(k):
    from pipeline.baselines.jerk_joints import ruckig_joints

    rng = np.random.default_rng(10 + k)
    q0, final, poses = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7), rng.uniform(-1, 1, (k, 7))
    r = ruckig_joints(q0, poses, final, *PANDA)
    assert r.ok, r.status
    assert r.duration <= r.stop_duration and len(r.via_times) == len(r.scales) == k
    Y = r.evaluate(np.array([0.0, *r.via_times, r.duration]), order=1)
    np.testing.assert_allclose(Y[0].T, np.concatenate([q0[None], poses, final[None]]), atol=1e-9)
    np.testing.assert_allclose(Y[1][:, [0, -1]], 0.0, atol=1e-9)
    for lim, peak in zip(PANDA, (r.peak_velocity, r.peak_acceleration, r.peak_jerk), strict=True):
        assert np.all(peak <= lim * (1 + 1e-9))
    one = ruckig_joints(q0, poses[:1], final, *PANDA)  # a (1, dof) via is the one-pose motion
    assert one.duration == ruckig_joints(q0, poses[0], final, *PANDA).duration
