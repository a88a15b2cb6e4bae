"""Fixed-time bounds (docs/model.md, "Fixed-time bounds"): the certified least peak |v|, |a|, |j|
through waypoints at fixed times against its closed forms, the article's task, an independent
HiGHS fine-grid LP and every motion of its class (Williams, the minimum-jerk spline, random
smooth motions); the minimum-jerk spline against its conditions and its closed-form cost."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy import sparse
from scipy.optimize import linprog

from pipeline import solve_batch
from pipeline.baselines.fixed_time import FixedTimeResult
from pipeline.baselines.least_peak import ENDS, GAP, least_peak
from pipeline.baselines.min_jerk import min_jerk_spline
from pipeline.baselines.williams import polynomial_profile, williams_through
from tests.support.runs import ROOT, run_cli
from tests.support.strategies import positions, resolvable

FIG8 = ([0.0, 1.5, 3.0], [30.0, 180.0, 120.0])
#: studies/multi-via-design.toml's waypoints and times.
MULTI = ([0.0, 1.2, 2.4, 3.6, 4.8], [0.0, 40.0, 100.0, 80.0, 20.0])


@st.composite
def waypoint_cases(draw, k_min=0, k_max=4):
    """Times ``0 < t_1 < .. < t_s`` (segments 0.2 to 1.5 s) and positions in [-100, 100]."""
    k = draw(st.integers(k_min, k_max))
    steps = draw(st.lists(st.floats(0.2, 1.5), min_size=k + 1, max_size=k + 1))
    p = draw(st.lists(st.floats(-100, 100), min_size=k + 2, max_size=k + 2))
    return np.concatenate([[0.0], np.cumsum(steps)]), np.array(p)


def _classes(order_max=3):
    return [(o, e) for o in range(2, order_max + 1) for e in ENDS if not (o == 2 and e == "va")]


def test_one_segment_at_rest_at_both_ends_has_least_jerk_32_D_over_T_cubed():
    for D, T in ((150.0, 1.5), (-7.0, 0.3), (1e3, 12.0)):
        r = least_peak([0.0, T], [10.0, 10.0 + D], 3, "va")
        assert r.status == "ok"
        assert r.bound == pytest.approx(32 * abs(D) / T ** 3, rel=1e-12)
    assert round(least_peak([0.0, 1.5], [0.0, 150.0], 3, "va").bound, 1) == 1422.2


def test_figure_8s_task_has_the_issues_least_peaks():
    expect = {(1, "free"): 100.0, (2, "v"): 194.9, (3, "v"): 578.3, (3, "va"): 659.6,
              (2, "free"): 170.0, (3, "free"): 412.6}
    for (order, end), value in expect.items():
        r = least_peak(*FIG8, order, end)
        assert r.ok and r.gap <= GAP, (order, end, r.status)
        assert round(r.bound, 1) == value, (order, end, r.bound)


def test_three_via_points_of_the_multi_via_design_have_least_jerk_168_4():
    r = least_peak(*MULTI, 3, "v")  # its rest = "v"
    assert r.ok and round(r.bound, 1) == 168.4


#: Cases of the benchmark (rounded) that the grid fallback closed before the fast path's
#: singular segments held as Newton creeps towards them (order 2) or from the start (order 3),
#: its free values by an active set on the box and Newton's damping. Each stays certified by the
#: fast path with its inputs moved by one ulp and under other dampings and watches.
FAST = [(2, "free", [0.0, 0.34, 1.06, 1.79, 2.4], [88.6, -59.9, -39.8, -39.1, -18.1]),
        (2, "v", [0.0, 0.28, 0.61, 0.92, 1.4, 2.16], [-70.5, 12.2, 4.9, 34.1, -10.4, -95.8]),
        (3, "free", [0.0, 0.85, 1.79, 2.57, 2.96], [57.9, -83.2, -90.7, 49.7, 87.3])]


@pytest.mark.parametrize("order, end, t, p", FAST)
def test_the_fast_path_certifies_these_cases_without_the_grid_lp(order, end, t, p):
    r = least_peak(t, p, order, end)
    assert r.status == "ok" and r.gap <= 1e-9, (r.status, r.gap)
    _check_certificate(r, np.array(t), np.array(p), order, end)


def test_order_1_is_the_largest_mean_slope_and_its_motion_is_piecewise_linear():
    t, p = np.array([0.0, 0.5, 2.0, 2.5]), np.array([0.0, 10.0, -5.0, 5.0])
    r = least_peak(t, p, 1)
    assert r.status == "ok" and r.gap == 0 and r.bound == 20.0
    Y = r.motion.profile(np.linspace(0, 2.5, 11))
    assert np.all(Y[2:] == 0)
    assert np.allclose(r.motion.profile(t)[0], p, atol=1e-12)


def _check_certificate(r, t, p, order, end):
    """The motion meets every constraint to 1e-9 relative, its peak is the upper bound, the
    dual's lower bound is below it and the gap is closed."""
    assert r.ok, r.status
    assert 0 <= r.gap <= GAP or abs(r.gap) < 1e-12
    assert r.lower <= r.upper * (1 + 1e-12)
    m = r.motion
    assert m.peak == pytest.approx(r.upper, rel=1e-12)
    B, T = max(np.max(np.abs(p - p[0])), 1e-300), t[-1]
    Y = m.profile(t)
    assert np.max(np.abs(Y[0] - p)) <= 1e-9 * B
    start = m.profile([0.0])[:, 0]
    assert np.all(start[1:order] == 0)
    end_state = m.profile([T])[:, 0]  # last cell's right part at T
    if end in ("v", "va"):
        assert abs(end_state[1]) <= 1e-9 * B / T
    if end == "va" and order == 3:
        assert abs(end_state[2]) <= 1e-9 * B / T ** 2
    eps = 1e-9 * T  # continuity below the order at every knot
    k = m.knots[1:-1]
    jump = m.profile(k + eps)[:order] - m.profile(k - eps)[:order]
    scale = np.array([B / T ** d for d in range(order)])[:, None]
    slope = np.max(np.abs(m.profile(m.knots)[1:order + 1]), axis=1)[:, None]  # over 2 eps
    assert np.all(np.abs(jump) <= 1e-9 * scale + 3 * eps * slope)


@settings(max_examples=60, deadline=None)
@given(waypoint_cases(), st.sampled_from(_classes()))
def test_every_bound_carries_a_certificate_its_motion_meets_the_waypoints(case, cls):
    t, p = case
    r = least_peak(t, p, *cls)
    _check_certificate(r, t, p, *cls)


def _reference(t, p, order, end, cells=1500):
    """An independent LP: piecewise-constant u on a uniform grid (HiGHS, tight tolerances), in
    units where t_s = 1 and the largest move is 1; its u projected onto the conditions, so its
    peak is that of an exactly feasible motion (HiGHS's own optimum may lie a little below)."""
    T, B = t[-1], max(np.max(np.abs(p - p[0])), 1e-300)
    e = np.linspace(0.0, 1.0, cells + 1)
    rows = [(ti / T, order - 1, (pi - p[0]) / B) for ti, pi in zip(t[1:], p[1:], strict=True)]
    if end in ("v", "va"):
        rows.append((1.0, order - 2, 0.0))
    if end == "va" and order == 3:
        rows.append((1.0, 0, 0.0))
    A = np.array([(np.maximum(c - e[:-1], 0) ** (d + 1) - np.maximum(c - e[1:], 0) ** (d + 1))
                  / math.factorial(d + 1) for c, d, _ in rows])
    b = np.array([r[2] for r in rows])
    n = cells
    I, ones = sparse.identity(n, format="csr"), sparse.csr_matrix(np.ones((n, 1)))
    A_ub = sparse.bmat([[I, -ones], [-I, -ones]], format="csr")  # |u_i| <= peak
    for method in ("highs", "highs-ipm"):  # the simplex may stop on numerical difficulties
        # (status 4: a random draw of order 3, times 0 .. 5.77, positions 0 0 0 18 40 1)
        res = linprog(np.r_[np.zeros(n), 1.0],
                      A_ub=A_ub, b_ub=np.zeros(2 * n), A_eq=np.hstack([A, np.zeros((len(b), 1))]), b_eq=b,
                      bounds=[(None, None)] * n + [(0, None)], method=method,
                      options={"primal_feasibility_tolerance": 1e-10,
                               "dual_feasibility_tolerance": 1e-10})
        if res.status != 4:
            break
    assert res.status == 0, res.message
    u = res.x[:n]
    u = u + A.T @ np.linalg.solve(A @ A.T, b - A @ u)
    return np.max(np.abs(u)) * B / T ** order


@settings(max_examples=25, deadline=None)
@given(waypoint_cases(k_min=1), st.sampled_from(_classes()))
@example(case=(np.array([0.0, 1.265625, 2.65625, 3.40625, 4.40625, 5.765625]),
               np.array([0.0, 0.0, 0.0, 18.0, 40.0, 1.0])), cls=(3, "v"))  # the reference's IPM
def test_bounds_agree_with_an_independent_fine_grid_highs_lp(case, cls):
    t, p = case
    r = least_peak(t, p, *cls)
    ref = _reference(t, p, *cls)  # a feasible motion's peak: an upper bound on the optimum
    assert r.ok, r.status
    assert r.bound <= ref * (1 + 1e-9)
    assert r.bound >= ref * (1 - GAP - 5e-3)  # the grid's own excess over the optimum: < 0.5 %


def _peak(profile, t_dense, order):
    return np.max(np.abs(profile[order]))


def _dense(t, per=4000):
    return np.unique(np.concatenate([np.linspace(a, b, per) for a, b in zip(t[:-1], t[1:],
                                                                            strict=True)]))


def _quintic_hermite(t, p, v, a, x):
    """The C2 motion of quintics with states (p, v, a) at the times ``t``, at ``x``: (4, M)."""
    out = np.zeros((4, x.size))
    j = np.clip(np.searchsorted(t, x, side="right") - 1, 0, len(t) - 2)
    for s in range(len(t) - 1):
        L = t[s + 1] - t[s]
        M = np.array([[L ** q * math.factorial(q) / math.factorial(q - d) / L ** d if q >= d else 0
                       for q in range(6)] for d in range(3)])
        A = np.vstack([np.eye(6)[[0]], np.eye(6)[[1]], 2 * np.eye(6)[[2]], M])
        c = np.linalg.solve(A, [p[s], v[s], a[s], p[s + 1], v[s + 1], a[s + 1]])
        on = j == s
        out[:, on] = polynomial_profile(c[None], (x[on] - t[s])[None], 3)[:, 0]
    return out


@settings(max_examples=40, deadline=None)
@given(waypoint_cases(), st.sampled_from(_classes()), st.data())
def test_no_motion_of_the_class_through_the_waypoints_has_a_lower_peak(case, cls, data):
    t, p = case
    order, end = cls
    r = least_peak(t, p, order, end)
    assert r.ok, r.status
    x = _dense(t)
    k = len(t) - 2
    peaks = []
    if k >= 1:  # Williams: at rest at both ends, C-infinity: in every class
        c, center = williams_through(p[0], p[None, 1:-1], p[-1], t[None, 1:-1], t[-1])
        peaks.append(_peak(polynomial_profile(c, (x - center[0])[None], 3)[:, 0], x, order))
    mj = min_jerk_spline(t[None], p[None])
    peaks.append(_peak(mj.profile(x), x, order))
    rand = st.floats(-300, 300)
    v = [0.0] + [data.draw(rand) for _ in range(k)]
    a = [0.0] + [data.draw(rand) for _ in range(k)]
    v.append(0.0 if end in ("v", "va") else data.draw(rand))
    a.append(0.0 if end == "va" else data.draw(rand))
    peaks.append(_peak(_quintic_hermite(t, p, np.array(v), np.array(a), x), x, order))
    assert r.bound <= min(peaks) * (1 + 1e-5)  # dense samples: below the true peaks by < 1e-5


def test_order_1_never_exceeds_any_motions_peak_velocity():
    t, p = FIG8
    mj = min_jerk_spline(np.array(t)[None], np.array(p)[None])
    x = np.linspace(0, 3, 30001)
    assert least_peak(t, p, 1).bound <= np.max(np.abs(mj.profile(x)[1]))


@pytest.mark.parametrize("times, positions, order, end, field", [
    ([0.0, 2.0, 1.0], [0, 1, 2], 3, "v", "times"),
    ([0.0, 1.0, 1.0], [0, 1, 2], 2, "free", "times"),
    ([0.0, np.nan, 2.0], [0, 1, 2], 3, "va", "finite"),
    ([0.0, 1.0, 2.0], [0, np.nan, 2], 2, "v", "finite"),
    ([0.0, 1.0], [0, 1, 2], 3, "v", "same number"),
    ([0.0, 1.0], [0, 1], 4, "v", "order"),
    ([0.0, 1.0], [0, 1], 3, "rest", "end"),
])
def test_bad_inputs_give_a_status_and_a_message_never_an_exception(times, positions, order,
                                                                   end, field):
    r = least_peak(times, positions, order, end)
    assert r.status.startswith("n/a: ") and field in r.status and "\n" not in r.status
    assert not r.ok and np.isnan(r.bound)


def test_a_motion_at_rest_has_bound_0():
    r = least_peak([0.0, 1.0, 2.0], [5.0, 5.0, 5.0], 3, "va")
    assert r.ok and r.bound == 0.0


# --- the minimum-jerk spline ---

def test_min_jerk_spline_on_figure_8_has_the_issues_peaks():
    s = min_jerk_spline(np.array(FIG8[0])[None], np.array(FIG8[1])[None])
    Y = s.profile(np.linspace(0, 3, 300001))
    assert round(np.max(np.abs(Y[1])), 1) == 161.2
    assert round(np.max(np.abs(Y[2])), 1) == 313.2
    # the issue's 1,442.7 is a 2,400-interval grid's value; the exact peak is j(0) = 13000 / 9
    assert np.max(np.abs(Y[3])) == pytest.approx(13000 / 9, rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(waypoint_cases())
def test_min_jerk_spline_passes_the_waypoints_at_rest_and_is_c4(case):
    t, p = case
    s = min_jerk_spline(t[None], p[None])
    B, T = max(np.max(np.abs(p)), 1.0), t[-1]
    assert np.allclose(s.profile(t)[0], p, atol=1e-9 * B)
    ends = s.profile([0.0, T])
    assert np.max(np.abs(ends[1:3])) <= 1e-8 * B / min(T, 1) ** 2
    for j in range(1, len(t) - 1):  # derivatives 1..4 of both pieces at the knot
        L = t[j] - t[j - 1]
        left = [np.polyval(np.polyder(s.c[0, j - 1, ::-1], d), L) for d in range(1, 5)]
        right = [s.c[0, j, d] * math.factorial(d) for d in range(1, 5)]
        assert np.allclose(left, right, rtol=1e-8, atol=1e-8 * B / T ** 4)


@settings(max_examples=30, deadline=None)
@given(waypoint_cases(k_min=1))
def test_min_jerk_cost_is_its_closed_form_and_below_williams(case):
    t, p = case
    s = min_jerk_spline(t[None], p[None])
    xg, wg = np.polynomial.legendre.leggauss(8)  # exact for degree <= 15 on each piece
    quad = 0.0
    for a, b in zip(t[:-1], t[1:], strict=True):
        x = 0.5 * (b - a) * xg + 0.5 * (a + b)
        quad += 0.5 * (b - a) * np.sum(wg * s.profile(x)[3] ** 2)
    assert s.jerk_cost()[0] == pytest.approx(quad, rel=1e-10)
    c, center = williams_through(p[0], p[None, 1:-1], p[-1], t[None, 1:-1], t[-1])
    xg, wg = np.polynomial.legendre.leggauss(12)
    x = 0.5 * t[-1] * (xg + 1)
    jw = polynomial_profile(c, (x - center[0])[None], 3)[3, 0]
    assert s.jerk_cost()[0] <= 0.5 * t[-1] * np.sum(wg * jw ** 2) * (1 + 1e-9)


def test_min_jerk_splines_of_many_cases_solve_at_once():
    rng = np.random.default_rng(3)
    t = np.concatenate([np.zeros((50, 1)), np.cumsum(rng.uniform(0.2, 1, (50, 3)), 1)], 1)
    p = rng.uniform(-50, 50, (50, 4))
    s = min_jerk_spline(t, p)
    for i in (0, 17, 49):
        one = min_jerk_spline(t[i:i + 1], p[i:i + 1])
        assert np.allclose(s.c[i], one.c[0], rtol=1e-12, atol=1e-9)
        assert np.allclose(s.profile(t[i], i)[0], p[i], atol=1e-9)


# --- the registry entries, through the CLI as a user runs them ---

_FIXED = ("least_velocity", "least_acceleration", "least_jerk", "min_jerk")
_PEAK = {"least_velocity": "v_peak", "least_acceleration": "a_peak", "least_jerk": "j_peak"}


def _study(name, inputs, via_points=""):
    flags = "\n".join(f"{b} = true" for b in _FIXED)
    return f'name = "{name}"\n[inputs]\n{inputs}\n{via_points}\n[sampling]\nsamples = 51\n' \
           f"[baselines]\n{flags}\n"


def _run(tmp_path, text):
    study = tmp_path / "study.toml"
    study.write_text(text)
    out = tmp_path / "run"
    r = run_cli("run", study, "--data", out, env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    return pd.read_parquet(out / "results.parquet")


def test_c2_homotopies_are_never_below_the_bounds_and_the_columns_are_filled(tmp_path):
    df = _run(tmp_path, _study("c2", 'q0 = 30.0\nvia = 180.0\nfinal = 120.0\nt_v = 1.5\n'
                                     't_s = 3.0\nn = [1.5, 4.0]\na = ["rest", 0.5]\n'
                                     'n_v = "c2"\na_v = "c2"'))
    assert (df["continuity"] == "C2").all()
    for b in _FIXED:
        assert df[f"{b}_status"].isin(["ok", "refined"]).all(), df[f"{b}_status"]
        assert np.allclose(df[f"{b}_duration"], df["t_s"])
        assert (df[f"{b}_ratio"] >= 1 - 1e-9).all(), (b, df[f"{b}_ratio"])
        assert (df[f"{b}_note"] == "").all()
    for b, peak in _PEAK.items():
        assert np.allclose(df[f"{b}_ratio"], df[peak] / df[f"{b}_bound"])
        assert (df[f"{b}_gap"] <= GAP).all()
        # the recorded motion's peak is the bound (to the gap)
        assert np.allclose(df[f"{b}_{peak}"], df[f"{b}_bound"], rtol=GAP)
    # the spline's ratio is the homotopy's jerk_cost metric over the spline's closed form
    assert np.allclose(df["min_jerk_ratio"], df["jerk_cost"] / df["min_jerk_cost"], rtol=1e-12)
    rest = (df["v_end"].abs() <= 1e-4 * df["v_peak"]).to_numpy()  # the rule "rest"'s rows
    assert rest.sum() == 2
    assert list(df.loc[rest, "least_jerk_end_condition"]) == ["v"] * int(rest.sum())
    assert list(df.loc[~rest, "least_jerk_end_condition"]) == ["free"] * int((~rest).sum())


def test_a_c1_homotopy_has_ratio_inf_for_jerk_and_says_why(tmp_path):
    df = _run(tmp_path, _study("fig8", 'q0 = 30.0\nvia = 180.0\nfinal = 120.0\nt_v = 1.5\n'
                                       't_s = 3.0\nn = 81.7467\na = 2.4\nn_v = 1.91\n'
                                       'a_v = 0.8734'))
    row = df.iloc[0]
    assert row["continuity"] == "C1"
    assert row["least_jerk_ratio"] == np.inf and "acceleration jumps" in row["least_jerk_note"]
    assert row["min_jerk_ratio"] == np.inf and "int j^2 is infinite" in row["min_jerk_note"]
    assert 1 <= row["least_acceleration_ratio"] < np.inf and row["least_acceleration_note"] == ""
    assert row["least_velocity_ratio"] == pytest.approx(row["v_peak"] / 100.0, rel=1e-12)
    assert round(row["least_jerk_bound"], 1) == 412.6  # Figure 8 ends moving: free end
    assert round(row["min_jerk_cost"], 3) == round(min_jerk_spline(
        np.array(FIG8[0])[None], np.array(FIG8[1])[None]).jerk_cost()[0], 3)


def test_three_via_points_run_at_their_own_times(tmp_path):
    df = _run(tmp_path, _study("k3", 'q0 = 0.0\nfinal = 20.0\nt_s = 4.8\nn = 2.0\na = "rest"',
                               '[via_points]\nvia = [40.0, 100.0, 80.0]\nt_v = [1.2, 2.4, 3.6]\n'
                               'n_v = 2.07757499042568\na_v = "c1"'))
    row = df.iloc[0]
    assert row["least_jerk_end_condition"] == "v"
    assert round(row["least_jerk_bound"], 1) == 168.4
    for b in _FIXED:
        assert row[f"{b}_status"] in ("ok", "refined")


def test_a_groups_motions_evaluated_at_once_are_each_ones_profile():
    rng = np.random.default_rng(5)
    cases = []
    for k in (0, 1, 3):
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1, k + 1))])
        cases.append((t, rng.uniform(-50, 50, k + 2)))
    results = []
    for (t, p), (order, end) in zip(cases, [(1, "free"), (2, "v"), (3, "va")], strict=True):
        r = least_peak(t, p, order, end)
        results.append(FixedTimeResult(duration=t[-1], profile=r.motion.profile,
                                       knots=r.motion.knots,
                                       coefficients=r.motion.coefficients()))
    s = min_jerk_spline(cases[2][0][None], cases[2][1][None])
    results.append(FixedTimeResult(duration=cases[2][0][-1], profile=lambda x: s.profile(x, 0),
                                   knots=s.times[0], coefficients=s.c[0]))
    x = np.stack([np.sort(np.r_[rng.uniform(0, r.duration, 40), 0.0, r.duration,  # and knots
                                np.resize(r.knots[:-1], 8)]) for r in results])  # (right limits)
    many = FixedTimeResult.evaluate_batch(results, x)
    for i, r in enumerate(results):
        one = r.evaluate(x[i])
        assert np.allclose(many[:, i], one, rtol=1e-9, atol=1e-9 * np.max(np.abs(one)))


@st.composite
def c2_homotopies(draw):
    """A homotopy through one via point, C2 there (``c2`` rule, t_v > 1), free at t_s or at
    rest (``rest``: v = 0, ``rest2``: v = a = 0), as solve()'s keyword arguments."""
    from hypothesis import reject

    from pipeline.core.domain import DomainError, pole_bound
    from pipeline.core.shapes import c2_via_shape, rest2_shape, rest_a

    t_v = draw(st.floats(1.2, 4.0))
    t_s = t_v + draw(st.floats(0.4, 4.0))
    end = draw(st.sampled_from(["free", "rest", "rest2"]))
    n = draw(st.floats(1.2, 30.0))
    try:
        n_v, a_v = c2_via_shape(t_v)
        if end == "rest2":
            n, a = rest2_shape(t_s)
        elif end == "rest":
            a = rest_a(t_s, n)
        else:
            a = float(pole_bound(t_s)) - draw(st.floats(0.05, 3.0))
    except DomainError:  # the rule's shape outside the domain for these times
        reject()
    q0, via, final = resolvable(draw(positions), draw(positions), draw(positions))
    return dict(q0=q0, via=via, final=final, t_v=t_v, t_s=t_s, n=n, a=a, n_v=n_v, a_v=a_v)


@settings(max_examples=60, deadline=None)
@given(c2_homotopies())
# a dual step beyond float range (y + Z step overflowed: a RuntimeWarning to the user)
@example(dict(q0=20.75, via=0.0, final=-176.0, t_v=2.0, t_s=4.1015625, n=2.0, a=2.0504629365049123,
              n_v=7.38905609893065, a_v=1.6534264097200273))
def test_no_c2_homotopy_peaks_below_the_bounds_of_its_own_end_state(c):
    """The homotopy is a motion of every class here (C2 at t_v, at rest at t = 0): its peaks
    |v|, |a|, |j| are never below the certified lower bounds at its own end state."""
    from pipeline.core.solvers import solve

    s = solve(**c)
    b = solve_batch({k: np.array([v]) for k, v in c.items()})
    m = {k: float(np.asarray(v)[0]) if np.asarray(v).dtype != object else v[0]
         for k, v in b.metrics().items()}
    if m["continuity"] != "C2" or s.status != "exact":
        return  # a via move too small for the class test's tolerance, or not solved
    v0 = abs(m["v_end"]) <= 1e-6 * m["v_peak"]
    a0 = abs(m["a_end"]) <= 1e-6 * m["a_peak"]
    end = ("va" if a0 else "v") if v0 else "free"
    t = np.array([0.0, c["t_v"], c["t_s"]])
    p = np.array([c["q0"], c["via"], c["final"]])
    for order, peak in ((1, "v_peak"), (2, "a_peak"), (3, "j_peak")):
        r = least_peak(t, p, order, "free" if order == 1 else ("v" if order == 2 and end == "va"
                                                                else end))
        assert r.ok, r.status
        assert m[peak] >= r.bound * (1 - 1e-9), (order, end, m[peak], r.bound)


def _with_fixed_time(study: str, **replace) -> str:
    """A shipped study's text with the four fixed-time baselines (and smaller settings)."""
    text = (ROOT / "studies" / study).read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    if "[baselines]" not in text:
        text += "\n[baselines]\n"
    return text.replace("[baselines]\n", "[baselines]\n" + "".join(f"{b} = true\n" for b in _FIXED))


def _trusted_and_below(df: pd.DataFrame, finite: tuple) -> None:
    for b in _FIXED:
        assert df[f"{b}_status"].isin(["ok", "refined"]).all(), df[f"{b}_status"]
        assert np.allclose(df[f"{b}_duration"], df["t_s"], rtol=1e-12)
    for b in finite:
        peak = _PEAK[b]
        assert np.isfinite(df[f"{b}_ratio"]).all(), (b, df[f"{b}_ratio"])
        assert (df[peak] >= df[f"{b}_bound"] * (1 - 1e-9)).all(), (b, df[[peak, f"{b}_bound"]])


def test_every_joint_of_a_robot_study_gets_its_bounds_at_the_motions_times(tmp_path):
    """panda-short (7 joints, a C1 design, time unit scaled with the duration): each joint is
    its own problem at the motion's times in seconds; C1 joints are in the |v| and |a| classes
    (ratios >= 1) and outside the |j| one (inf, and the note says why); the run's verdict line
    speaks radians."""
    text = _with_fixed_time("panda-short.toml", **{"population = 15": "population = 8",
                                                   "generations = 60": "generations = 8"})
    study = tmp_path / "panda.toml"
    study.write_text(text)
    r = run_cli("run", study, "--data", tmp_path / "run", "--no-recordings", env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    df = pd.read_parquet(tmp_path / "run" / "results.parquet")
    assert len(df) == 7 and df["joint_name"].is_unique and (df["continuity"] == "C1").all()
    assert (df["t_s"] != 3.0).all()  # seconds: the scaled motion's, not the model's 3
    _trusted_and_below(df, ("least_velocity", "least_acceleration"))
    assert np.isinf(df["least_jerk_ratio"]).all() and (df["least_jerk_note"] != "").all()
    worse = [line for line in r.stdout.splitlines() if "WORSE" in line]
    assert worse and all(" deg" not in line for line in worse), r.stdout


def test_a_limits_first_study_gets_its_bounds_at_the_shortest_t_s_found(tmp_path):
    text = _with_fixed_time("limits.toml", **{"n = [5.0, 20.0, 81.7467]": "n = [5.0, 20.0]",
                                              "a = [1.95, 2.4]": "a = 1.95",
                                              "j_max = [5000.0, 1e5]": "j_max = 1e5"})
    df = _run(tmp_path, text)
    assert len(df) == 2 and (df["t_s"] != 3.0).all()  # the shortest found, not the given 3 s
    _trusted_and_below(df, ("least_velocity", "least_acceleration"))
    assert (df["least_velocity_bound"] <= df["v_peak"]).all() and (df["v_peak"] <= 200 * (1 + 1e-6)).all()


def test_the_grid_is_refined_around_the_roots_of_the_lps_own_dual_too():
    """A case a random draw found: refined around the best certificate's dual alone, the grid LP
    returned the same dual for 8 rounds and the gap stayed at 0.24 % (``inaccurate``)."""
    t, p = np.arange(6.0), np.array([46.5625, 46.5625, 0.0, 0.0, 30.6875, 0.0])
    r = least_peak(t, p, 2, "free")
    assert r.status == "refined", r.status
    _check_certificate(r, t, p, 2, "free")
