"""Time-optimal baselines: exact 1-DOF optimum, toppra retiming, ruckig (real solves, no mocks).

Test paths are built here (no dependency on ``pipeline.core.model``): the clamped spline
30 -> 180 -> 120 in 3 s, Williams' sixth-order polynomial (eq. 27), a flat-start path with every
derivative 0 at t = 0 (homotopy-like), and kinked paths.
"""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from pipeline.baselines import retime_path, retime_waypoints
from pipeline.baselines.jerk import ruckig_best_via, ruckig_through_via
from pipeline.baselines.optimum import (
    breakpoints,
    optimal_duration,
    path_optimal_duration,
    rest_to_rest_time,
    turning_points,
)
from pipeline.baselines.result import TRUSTED
from pipeline.baselines.toppra_path import CERT_RTOL
from pipeline.baselines.toppra_setup import ERROR_COEF, drop_slivers

V, A = 200.0, 500.0  # NOTES.md limits for 30 -> 180 -> 120
SPLINE = CubicSpline([0, 1.5, 3], [30, 180, 120], bc_type="clamped")
SPLINE_PEAK = float(SPLINE(1.68))  # its turning point: SPLINE'(1.68) = 0 exactly
SPLINE_OPTIMUM = float(rest_to_rest_time(SPLINE_PEAK - 30, V, A)
                       + rest_to_rest_time(SPLINE_PEAK - 120, V, A))


def rel(x, ref):
    return x / ref - 1.0


# ----------------------------------------------------------------------------------------------
# test paths
# ----------------------------------------------------------------------------------------------


def williams():
    """Williams 2013 sextic: q(0)=30, q'(0)=q''(0)=0, q(1.5)=180, q(3)=120, q'(3)=q''(3)=0."""

    def row(t, d):
        return [math.perm(k, d) * t ** (k - d) if k >= d else 0.0 for k in range(7)]

    M = np.array([row(0, 0), row(0, 1), row(0, 2), row(1.5, 0), row(3, 0), row(3, 1), row(3, 2)])
    return np.polynomial.Polynomial(np.linalg.solve(M, [30, 0, 0, 180, 120, 0, 0]))


def flat_start(t):
    """q = 30 + 200 e^(1 - 3/t) (1 - t/3): all derivatives 0 at t = 0, one turning point,
    sharp end (q(3) = 30, q'(3) = -200/3). Returns q, dq/dt, and the exact turning time."""
    t = np.asarray(t, dtype=float)
    pos = t > 0
    e = np.zeros_like(t)
    with np.errstate(under="ignore"):
        e[pos] = np.exp(1.0 - 3.0 / t[pos])
    tt = np.where(pos, t, 1.0)
    q = 30 + 200 * e * (1 - t / 3)
    dq = np.where(pos, 200 * e * (3 / tt**2 * (1 - t / 3) - 1 / 3), 0.0)
    return q, dq, (-3 + math.sqrt(45)) / 2  # 9 - 3t - t^2 = 0


def kinked(turn, m=1001, duplicate=True):
    """q = 30 + 60 t^2 on [0, 1], then slope 30.. (same direction) or -40 (reversal) to t = 2."""
    tl, tr = np.linspace(0, 1, m), np.linspace(1, 2, m)
    q_l, d_l = 30 + 60 * tl**2, 120 * tl
    if turn:
        q_r, d_r = 90 - 40 * (tr - 1), np.full(m, -40.0)
    else:
        q_r, d_r = 90 + 30 * (tr - 1) + 15 * (tr - 1) ** 2, 30 + 30 * (tr - 1)
    k = 0 if duplicate else 1  # the kink sample twice (left, right limit) or once (left)
    t = np.concatenate([tl, tr[k:]])
    return t / 2, np.concatenate([q_l, q_r[k:]]), 2 * np.concatenate([d_l, d_r[k:]])


# ----------------------------------------------------------------------------------------------
# optimum.py
# ----------------------------------------------------------------------------------------------


def test_rest_to_rest_hand_cases():
    assert rest_to_rest_time(60, V, A) == pytest.approx(2 * math.sqrt(60 / 500), rel=1e-15)
    assert rest_to_rest_time(150, V, A) == pytest.approx(150 / 200 + 200 / 500, rel=1e-15)
    assert rest_to_rest_time(-150, V, A) == rest_to_rest_time(150, V, A)
    assert rest_to_rest_time(0.0, V, A) == 0.0
    # the boundary D = v^2 / a = 80: both branches give 0.8, continuously
    d = 80.0
    assert rest_to_rest_time(d, V, A) == pytest.approx(0.8, rel=1e-15)
    for x in (d * (1 - 1e-9), d * (1 + 1e-9)):
        assert rest_to_rest_time(x, V, A) == pytest.approx(0.8, rel=1e-8)
    # infinite limits: pure triangle / pure cruise
    assert rest_to_rest_time(2.0, math.inf, 2.0) == pytest.approx(2.0)
    assert rest_to_rest_time(2.0, 4.0, math.inf) == pytest.approx(0.5)


def test_rest_to_rest_broadcasts_and_rejects_bad_limits():
    out = rest_to_rest_time(np.array([[10.0], [100.0]]), np.array([100.0, 200.0]), 500.0)
    assert out.shape == (2, 2)
    assert out[1, 1] == pytest.approx(100 / 200 + 200 / 500)
    with pytest.raises(ValueError, match="v_max"):
        rest_to_rest_time(1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="a_max"):
        rest_to_rest_time(1.0, 1.0, np.nan)


def test_optimal_duration_spline_30_180_120():
    assert SPLINE(1.68, 1) == pytest.approx(0.0, abs=1e-12)
    assert SPLINE_OPTIMUM == pytest.approx(1.88436, abs=1e-5)  # NOTES.md
    s = np.linspace(0, 3, 301)
    cs = CubicSpline([0, 1.5, 3], [30, 180, 120], bc_type="clamped")
    bp = breakpoints(cs(s), cs(s, 1), s)
    assert bp[1] == pytest.approx(cs(1.68), abs=1e-9)  # turning point of the clamped spline
    assert optimal_duration(bp, V, A) == pytest.approx(1.88436, abs=1e-5)
    assert path_optimal_duration(cs(s), V, A, cs(s, 1), s) == pytest.approx(SPLINE_OPTIMUM,
                                                                            rel=1e-12)
    # through the waypoints themselves, stopping at 180 (two rest-to-rest legs; = ruckig)
    assert optimal_duration([30, 180, 120], V, A) == pytest.approx(1.84282, abs=1e-5)
    # vectorized over cases
    out = optimal_duration(np.array([[30, 180, 120], [0, 150, 150]]), V, A)
    assert out.shape == (2,)
    assert out[1] == pytest.approx(1.15)


def test_breakpoints_zeros_noise_and_refinement():
    x = np.linspace(-1, 1, 101)  # includes 0 exactly
    # non-turning stationary point: dq/ds exactly 0 at an interior sample is a stop
    np.testing.assert_allclose(breakpoints(x**3, 3 * x**2, x), [-1, 0, 1], atol=1e-15)
    # ... unknowable from positions alone (no plateau): no stop
    np.testing.assert_allclose(breakpoints(x**3), [-1, 1])
    # exact zeros at a flat start, and tiny noise (below the 1e-10 relative tolerance)
    s = np.linspace(0, 3, 3001)
    q, dq, t_turn = flat_start(s)
    bp = breakpoints(q, dq, s)
    assert bp.size == 3 and bp[1] == pytest.approx(flat_start(t_turn)[0], abs=1e-9)
    noisy = q + 1e-12 * np.random.default_rng(0).standard_normal(q.size)
    assert breakpoints(noisy).size == 3
    assert turning_points(noisy) == pytest.approx(bp[1:2], abs=1e-6)
    # Hermite refinement: 11 samples locate the clamped spline's extreme exactly
    cs = CubicSpline([0, 1.5, 3], [30, 180, 120], bc_type="clamped")
    s11 = np.linspace(0, 3, 11)
    assert breakpoints(cs(s11), cs(s11, 1), s11)[1] == pytest.approx(cs(1.68), abs=1e-9)
    # exact turning positions given by the caller are used as they are
    np.testing.assert_allclose(breakpoints(q, turning=[bp[1]]), bp)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-100, 100), min_size=3, max_size=6))
def test_breakpoints_match_exact_spline_extrema(ys):
    """Dense samples of a random clamped spline: the optimum from its exact turning points."""
    knots = np.linspace(0, 1, len(ys))
    cs = CubicSpline(knots, ys, bc_type="clamped")
    roots = np.unique(cs.derivative().roots(extrapolate=False))
    turns = roots[(roots > 1e-9) & (roots < 1 - 1e-9) & (np.abs(cs(roots, 2)) > 1e-6)]
    s = np.union1d(np.linspace(0, 1, 2001), knots)
    exact = optimal_duration(np.concatenate([[ys[0]], cs(turns), [ys[-1]]]), 50.0, 80.0)
    got = path_optimal_duration(cs(s), 50.0, 80.0, cs(s, 1), s)
    assert got == pytest.approx(exact, rel=1e-9, abs=1e-12)


# ----------------------------------------------------------------------------------------------
# toppra_path.py (toppra)
# ----------------------------------------------------------------------------------------------


def assert_within_error(r, optimum, n):
    """toppra's stated error: |T / T* - 1| <= ERROR_COEF / n (so never more below either)."""
    assert r.status == "ok", r.status
    assert r.optimum == pytest.approx(optimum, rel=1e-9)
    assert abs(rel(r.duration, optimum)) <= ERROR_COEF / n


@pytest.mark.parametrize("parameter", ["s", "arc"])
@pytest.mark.parametrize("n", [200, 1000])
def test_retime_waypoints_spline(n, parameter):
    r = retime_waypoints([0, 1.5, 3], [30, 180, 120], V, A, gridpoints=n, parameter=parameter)
    assert_within_error(r, SPLINE_OPTIMUM, n)
    assert r.duration > r.optimum  # measured: s +0.12 % (200), +0.023 % (1000); arc less
    assert r.gridpoints == n and r.solve_time > 0
    assert r.peak_velocity == pytest.approx(V, rel=1e-3)
    assert r.peak_acceleration == pytest.approx(A, rel=1e-3)
    # the motion: rest to rest, within the limits, through the via point
    t = np.linspace(0, r.duration, 4001)
    P = r.evaluate(t)
    assert P.shape == (4, t.size)
    np.testing.assert_allclose(P[:2, [0, -1]], [[30, 120], [0, 0]], atol=1e-9)
    assert P[2, 0] == pytest.approx(A) and P[2, -1] == pytest.approx(A)  # one-sided limits
    assert np.max(np.abs(P[1])) <= V * 1.001 and np.max(np.abs(P[2])) <= A * 1.001
    assert np.max(P[0]) == pytest.approx(SPLINE_PEAK, abs=1e-3)
    tv = r.via_time(180.0)
    assert 0 < tv < r.duration and r.evaluate([tv])[0, 0] == pytest.approx(180.0, abs=1e-9)
    assert P[0][t < tv].max() < 180.0 + 1e-9  # first crossing
    assert math.isnan(r.via_time(500.0))
    assert r.evaluate([-1.0, r.duration + 1.0], order=1).tolist() == [[30, 120], [0, 0]]


def test_retime_path_williams_under_its_own_peaks():
    # NOTES.md: 2.50820 s exact, toppra N = 500 2.51748 s. The exact optimum of the exact
    # polynomial under (158.229, 283.464) is 2.503936 s (turning point 185.6165 at t = 1.7009;
    # the same from ruckig with j = inf), toppra N = 500: 2.51071 s here.
    W = williams()
    t = np.linspace(0, 3, 3001)
    v, a = 158.229, 283.464
    peak = W(1.70089286)
    exact = float(optimal_duration([30, peak, 120], v, a))
    assert exact == pytest.approx(2.503936, abs=1e-6)
    r = retime_path(t / 3, W(t), 3 * W.deriv()(t), v, a, gridpoints=500, parameter="s")
    assert_within_error(r, exact, 500)
    assert r.duration == pytest.approx(2.51071, abs=5e-4)
    # in arc length (the polyline through 30, 185.6165, 120), with the optimum's switching
    # points as gridpoints, toppra's answer is the optimum to rounding
    arc = retime_path(t / 3, W(t), 3 * W.deriv()(t), v, a, gridpoints=500)
    assert_within_error(arc, exact, 500)
    certified = retime_path(t / 3, W(t), 3 * W.deriv()(t), v, a)
    assert certified.status == "ok" and abs(certified.excess) < 1e-6
    assert certified.gridpoints < 50 and certified.peak_acceleration <= a * (1 + 1e-9)


@pytest.mark.parametrize("parameter", ["s", "arc"])
@pytest.mark.parametrize("n", [300, 1000])
def test_retime_path_flat_start(n, parameter):
    """Every derivative 0 at the start (toppra failed there in s: the flat stretch is trimmed;
    in arc length it has length 0)."""
    t = np.linspace(0, 3, 4001)
    q, dq, t_turn = flat_start(t)
    exact = float(optimal_duration([30, flat_start(t_turn)[0], 30], 120.0, 400.0))
    r = retime_path(t / 3, q, 3 * dq, 120.0, 400.0, gridpoints=n, parameter=parameter)
    assert_within_error(r, exact, n)
    P = r.evaluate(np.linspace(0, r.duration, 2001))
    assert abs(P[0, 0] - 30) < 1e-12 and abs(P[0, -1] - 30) < 1e-9
    assert np.max(P[0]) == pytest.approx(flat_start(t_turn)[0], abs=1e-3)


@pytest.mark.parametrize("turn", [False, True])
def test_retime_path_kinks(turn):
    """A velocity jump given as two samples with equal s is joined exactly; given once, the
    Hermite blip between samples makes toppra's motion in s infeasible: a LimitViolation. In
    arc length only the breakpoints matter: both are the optimum."""
    v, a, n = 100.0, 300.0, 300
    exact = float(optimal_duration([30, 90, 50] if turn else [30, 135], v, a))
    r = retime_path(*kinked(turn), v, a, gridpoints=n, parameter="s")
    assert_within_error(r, exact, n)
    bad = retime_path(*kinked(turn, duplicate=False), v, a, gridpoints=n, parameter="s")
    assert bad.status == "LimitViolation" and math.isnan(bad.duration)
    assert bad.peak_acceleration > 100 * a
    for duplicate in (True, False):
        arc = retime_path(*kinked(turn, duplicate=duplicate), v, a)
        assert arc.status == "ok" and arc.excess == pytest.approx(0.0, abs=1e-6), arc.status


def test_arc_length_stops_at_a_stationary_point_and_resolves_a_tiny_reversal():
    """In arc length every breakpoint is a rest: at a zero-slope inflection (q = x^3) the joint
    stops as on the path in s (a pass without stopping would be 28 % below the optimum, and
    flagged); a leg of 1.2e-10 of the range (a reversal of 1.6e-6 at the start, found by a
    random search; toppra failed on it when legs had their length in sigma) is stretched to
    its own optimal duration."""
    x = np.linspace(-1.0, 1.0, 101)
    r = retime_path(x, x**3, 3 * x**2, 2.0, 3.0)
    exact = float(optimal_duration([-1.0, 0.0, 1.0], 2.0, 3.0))
    assert r.status == "ok" and r.duration == pytest.approx(exact, rel=1e-7)
    assert r.evaluate([r.via_time(0.0)], order=1)[1, 0] == pytest.approx(0.0, abs=1e-9)
    assert exact > 1.38 * float(optimal_duration([-1.0, 1.0], 2.0, 3.0))
    from pipeline import solve_batch
    from pipeline.core.paths import case_path

    c = dict(q0=27.742250955659642, via=8.967263315446076e-244, final=-188.85872638525046,
             t_v=2.6802056362810536, t_s=2.821269090822162, n=1.1606191215402177,
             a=-1.6663203201669927, n_v=1.1606191215402177, a_v=1.3242667186904942)
    s, q, dq = case_path(solve_batch({k: [v] for k, v in c.items()}), 0)
    bp = breakpoints(q, dq, s)
    assert bp.size == 6 and 0 < abs(bp[1] - bp[0]) < 1e-9 * np.ptp(q)
    r = retime_path(s, q, dq, 20185.514536855735, 147755.93449161225)
    assert r.status == "ok" and abs(r.excess) <= 1e-6, r.status


def test_retime_failures_are_statuses():
    t = np.linspace(0, 3, 301)
    q, dq, _ = flat_start(t)
    cases = [
        retime_path(t, q, dq, 0.0, 1.0),  # v_max = 0
        retime_path(t, q, dq, 1.0, np.nan),
        retime_path(t, q, dq, 1.0, 1.0, gridpoints=1),
        retime_path(t[::-1], q, dq, 1.0, 1.0),  # decreasing s
        retime_path(t, q[:-1], dq, 1.0, 1.0),  # shape mismatch
        retime_path(t, np.where(t > 1, np.nan, q), dq, 1.0, 1.0),
        retime_path(np.zeros(5), np.arange(5.0), np.ones(5), 1.0, 1.0),  # s does not move
        retime_path(np.r_[0, 1, 1, 2.0], np.r_[0, 1, 2, 3.0], np.ones(4), 1.0, 1.0),  # jump in q
        retime_waypoints([0, 2, 1], [0, 1, 2], 1.0, 1.0),  # times not increasing
        retime_waypoints([0, 1.5, 3], [30, 180, 120], -1.0, 500.0),
        retime_path(t, q, dq, 1.0, 1.0, parameter="time"),
    ]
    for r in cases:
        assert r.status.startswith("error: ") and math.isnan(r.duration), r.status
        assert np.isnan(r.evaluate([0.0, 1.0])).all() and math.isnan(r.via_time(0.0))
    # no motion: nothing to retime
    r = retime_path(t, np.full(t.size, 5.0), np.zeros(t.size), 1.0, 1.0)
    assert r.ok and r.duration == 0.0 and r.evaluate([0.0, 1.0])[0].tolist() == [5.0, 5.0]


# ----------------------------------------------------------------------------------------------
# jerk.py (ruckig)
# ----------------------------------------------------------------------------------------------


def test_ruckig_notes_values():
    r = ruckig_through_via(30, 180, 120, V, A, math.inf)
    assert r.ok and r.duration == pytest.approx(1.84282, abs=1e-5)
    assert r.duration == pytest.approx(optimal_duration([30, 180, 120], V, A), rel=1e-12)
    assert r.via_time == pytest.approx(1.15) and r.peak_jerk == math.inf
    r = ruckig_through_via(30, 180, 120, V, A, 5000.0)
    assert r.ok and r.duration == pytest.approx(2.0500, abs=1e-4) and r.peak_jerk == 5000.0
    assert r.peak_velocity == pytest.approx(V) and r.peak_acceleration == pytest.approx(A)


def test_ruckig_evaluate_matches_at_time():
    from ruckig import InputParameter, Ruckig, Trajectory

    r = ruckig_through_via(-20, 75, 10, 90.0, 250.0, 1700.0)
    otg, inp = Ruckig(1), InputParameter(1)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [90.0], [250.0], [1700.0]
    legs = []
    for a, b in ((-20, 75), (75, 10)):
        inp.current_position, inp.target_position = [a], [b]
        traj = Trajectory(1)
        otg.calculate(inp, traj)
        legs.append(traj)
    t = np.linspace(0, r.duration, 997)
    ref = np.array([legs[0].at_time(x) if x <= r.via_time else legs[1].at_time(x - r.via_time)
                    for x in t])[:, :, 0].T
    P = r.evaluate(t)
    assert P.shape == (4, t.size)
    np.testing.assert_allclose(P[:3], ref, atol=1e-9)
    assert np.max(np.abs(P[3])) <= 1700.0 * (1 + 1e-12)
    assert r.evaluate([r.via_time])[0, 0] == pytest.approx(75.0, abs=1e-9)


# millidegrees: distances 0 or >= 1e-3 (ruckig rounds distances near 1e-15 to no motion)
positions = st.integers(-500_000, 500_000).map(lambda k: k / 1000)


@settings(max_examples=150, deadline=None)
@given(positions, positions, positions, st.floats(1, 1000), st.floats(1, 5000),
       st.floats(10, 1e5))
def test_ruckig_matches_exact_optimum(q0, via, final, v, a, j):
    """j = inf: the acceleration-limited optimum (each leg rest to rest) to 1e-6; finite j: >=."""
    exact = float(optimal_duration([q0, via, final], v, a))
    r = ruckig_through_via(q0, via, final, v, a, math.inf)
    assert r.ok, r.status
    assert r.duration == pytest.approx(exact, rel=1e-6, abs=1e-12)
    assert r.via_time == pytest.approx(float(rest_to_rest_time(via - q0, v, a)), rel=1e-6,
                                       abs=1e-12)
    rj = ruckig_through_via(q0, via, final, v, a, j)
    assert rj.ok, rj.status
    assert rj.duration >= exact * (1 - 1e-9) - 1e-12
    assert rj.peak_jerk <= j * (1 + 1e-9)


@settings(max_examples=60, deadline=None)
@given(positions, positions, positions, st.floats(1, 1000), st.floats(1, 5000),
       st.sampled_from([math.inf, 2000.0]))
def test_ruckig_best_via_velocity(q0, via, final, v, a, j):
    """The searched via velocity is never worse than a stop; without a jerk limit, a via point
    on the way (no turning) costs nothing: one rest-to-rest move over |final - q0|."""
    assume(abs(via - q0) > 1e-3 and abs(final - via) > 1e-3)
    stop = ruckig_through_via(q0, via, final, v, a, j)
    best = ruckig_best_via(q0, via, final, v, a, j)
    assert best.ok and best.duration <= stop.duration * (1 + 1e-12)
    assert abs(best.via_velocity) <= v
    assert best.evaluate([best.via_time])[0, 0] == pytest.approx(via, abs=1e-6 * (1 + abs(via)))
    if math.isinf(j) and (via - q0) * (final - via) > 0:
        one_move = float(rest_to_rest_time(abs(final - q0), v, a))
        assert best.duration == pytest.approx(one_move, rel=1e-6)


def test_ruckig_failures_are_statuses():
    for args in [(0, 1, 2, 0.0, 1.0, 1.0), (0, 1, 2, 1.0, -1.0, 1.0), (0, 1, 2, 1.0, 1.0, 0.0),
                 (0, np.nan, 2, 1.0, 1.0, 1.0), (0, 1e12, 2, 200.0, 500.0, 1e3),
                 ("x", 1, 2, 1.0, 1.0, 1.0)]:
        r = ruckig_through_via(*args)
        assert not r.ok and r.status.startswith("error") and math.isnan(r.duration), r.status
        assert np.isnan(r.evaluate([0.0])).all()


# --- the homotopy's own paths: t_s / T* >= 1 -------------------------------------------------

def _homotopy_rows(cases):
    import pandas as pd

    from pipeline.run.cases import solve_chunk

    df = pd.DataFrame(cases)
    df["case_id"] = [f"c{i}" for i in range(len(df))]
    df["label"], df["method"], df["tol"], df["max_iter"] = "", "closed-form", 1e-12, 1000
    df["s_v0"], df["samples"] = np.nan, 51
    return solve_chunk(df, {"toppra_path": True, "optimal_path": True})


@st.composite
def c1_rest_cases(draw):
    """Via-point cases C1 at t_v and at rest at t_s, by the closed-form rules (valid by
    construction: the bases are drawn below the rules' pole limits)."""
    from pipeline.core.shapes import c1_a_v, rest_a
    from tests.support.strategies import zero_slope_bases

    t_s = draw(st.floats(2.0, 8.0))
    t_v = t_s * draw(st.floats(0.6, 0.85))
    n_v, n = draw(zero_slope_bases(t_v, cap=20.0)), draw(zero_slope_bases(t_s, cap=4.0))
    pos = st.floats(-180.0, 180.0)
    q0 = draw(pos)
    via = q0 + draw(st.sampled_from([-1, 1])) * draw(st.floats(1.0, 180.0))
    final = via + draw(st.sampled_from([-1, 1])) * draw(st.floats(1.0, 180.0))
    return dict(q0=q0, via=via, final=final, t_v=t_v, t_s=t_s, n=n, a=rest_a(t_s, n), n_v=n_v,
                a_v=c1_a_v(t_v, n_v))


@settings(max_examples=15, deadline=None)
@given(st.lists(c1_rest_cases(), min_size=1, max_size=3))
def test_a_c1_rest_to_rest_homotopy_is_never_faster_than_the_optimum(cases):
    """A homotopy trajectory that is C1 and ends at rest is itself a rest-to-rest motion along
    its path within its own peak |v|, |a|, so t_s / T* >= 1: exactly for the 1-DOF optimum,
    within toppra's error for toppra."""
    rows = _homotopy_rows(cases)
    assert (rows["continuity"] != "C0").all()
    assert (rows["optimal_path_ratio"] >= 1 - 1e-6).all()
    ok = rows["toppra_path_status"].isin(TRUSTED)
    assert (rows.loc[ok, "toppra_path_ratio"] >= 1 - CERT_RTOL).all()


@settings(max_examples=20, deadline=None)
@given(st.lists(c1_rest_cases(), min_size=10, max_size=10))
def test_toppra_path_is_certified_on_c1_rest_paths(cases):
    """200 random C1 homotopy paths ending at rest: toppra's duration is within CERT_RTOL of the
    exact optimum of the same path (status ok or refined), or flagged ``inaccurate (+x.x %)``
    with no duration; never below the optimum by more than the tolerance."""
    rows = _homotopy_rows(cases)
    status = rows["toppra_path_status"]
    trusted = status.isin(TRUSTED)
    flagged = status.str.startswith("inaccurate (+")
    assert (trusted | flagged).all(), status[~(trusted | flagged)].tolist()
    err = rows["toppra_path_duration"] / rows["optimal_path_duration"] - 1.0
    assert (err[trusted].abs() <= CERT_RTOL).all(), err[trusted].describe()
    assert rows.loc[flagged, "toppra_path_duration"].isna().all()
    assert rows.loc[flagged, "toppra_path_ratio"].isna().all()


def test_toppra_path_refines_where_the_first_pass_misses():
    """Figure 8's path under tighter limits than its own peaks, in s: the first pass
    (START_GRIDPOINTS placed by the optimum) and a refinement; the status says which, the result
    is within CERT_RTOL of the exact optimum, and a fixed uniform count below the tolerance says
    ``inaccurate``. In arc length the first pass is the optimum to rounding."""
    from pipeline import solve_batch
    from pipeline.core.paths import case_path

    b = solve_batch(dict(q0=[30.0], via=[180.0], final=[120.0], t_v=[1.5], t_s=[3.0], n=[81.7467],
                         a=[2.4], n_v=[1.91], a_v=[0.8734]))
    s, q, dq = case_path(b, 0)
    r = retime_path(s, q, dq, 200.0, 500.0, parameter="s")
    assert r.ok and r.status in TRUSTED and r.gridpoints < 1000
    assert 0 <= r.excess <= CERT_RTOL and r.duration == pytest.approx(r.optimum * (1 + r.excess))
    assert (r.status == "ok") == (r.passes == 1)
    coarse = retime_path(s, q, dq, 200.0, 500.0, gridpoints=60, parameter="s")
    assert coarse.status == f"inaccurate (+{100 * coarse.excess:.1f} %)" and not coarse.ok
    assert math.isnan(coarse.duration) and coarse.toppra_duration > coarse.optimum
    tight = retime_path(s, q, dq, 200.0, 500.0, rtol=1e-3, parameter="s")
    assert tight.status == "refined" and tight.passes > 1 and tight.excess <= 1e-3
    arc = retime_path(s, q, dq, 200.0, 500.0, rtol=1e-6)
    assert arc.status == "ok" and arc.passes == 1 and abs(arc.excess) <= 1e-6
    assert arc.duration == pytest.approx(r.optimum, rel=1e-6) and arc.gridpoints < 60


def test_a_sliver_after_t_v_does_not_stop_toppra():
    """Regression: t_v / t_s = 0.6 put a uniform sample one ulp after t_v, a Hermite segment of
    length ~1e-16 with q'' ~ 1e16: toppra stopped there, +3.4 % over the exact optimum (found by
    the C1 test above). The sliver is dropped; the certified result is within tolerance."""
    from pipeline import solve_batch
    from pipeline.core.paths import case_path
    from pipeline.core.shapes import c1_a_v, rest_a

    t_s, n, n_v = 4.54953518487576, 1.0451061700988682, 1.1920079323988686
    t_v = t_s * 0.6
    b = solve_batch(dict(q0=[0.0], via=[-1.0], final=[-2.0], t_v=[t_v], t_s=[t_s], n=[n],
                         a=[rest_a(t_s, n)], n_v=[n_v], a_v=[c1_a_v(t_v, n_v)]))
    s, q, dq = case_path(b, 0)
    gaps = np.diff(s)
    assert np.any((gaps > 0) & (gaps < 1e-12))  # the sliver is in the sampled path
    v, a = np.max(np.abs(dq)) / t_s, 3572.677602401701
    r = retime_path(s, q, dq, v, a, gridpoints=2000, parameter="s")
    assert r.status == "ok" and r.excess < 0.005  # was +3.4 % (a stop at t_v)
    s2, Q2, dQ2 = drop_slivers(s, q[None], dq[None])
    assert s2.size == s.size - 1 and np.all((np.diff(s2) == 0) | (np.diff(s2) > 1e-12))
    assert np.count_nonzero(np.diff(s2) == 0) == 1  # the kink at t_v is kept
    # t_v = 1.8 - 1 ulp, t_s = 3: the sliver has the kink's s (three equal s: was an error)
    b = solve_batch(dict(q0=[0.0], via=[-1.0], final=[-2.0], t_v=[1.7999999999999998], t_s=[3.0],
                         n=[2.5], a=[rest_a(3.0, 2.5)], n_v=[10.5], a_v=[c1_a_v(1.8, 10.5)]))
    s, q, dq = case_path(b, 0)
    assert np.count_nonzero(np.diff(s) == 0) == 2
    for parameter in ("s", "arc"):
        r = retime_path(s, q, dq, np.max(np.abs(dq)) / 3.0, 500.0, parameter=parameter)
        assert r.ok, r.status


def _retimed_with_own_peaks(c, parameter):
    from pipeline import solve_batch
    from pipeline.core.metrics import trajectory_metrics
    from pipeline.core.paths import case_path

    b = solve_batch({k: [float(x)] for k, x in c.items()})
    p = b.inputs
    m = trajectory_metrics(b.profiles, p["t_v"], p["t_s"], p["q0"], p["via"], p["final"])
    v, a = float(m["v_peak"][0]), float(m["a_peak"][0])
    return m["continuity"][0], retime_path(*case_path(b, 0), v, a, parameter=parameter), v, a


@pytest.mark.parametrize("continuity", ["C0", "C1"])
def test_a_still_flat_end_term_after_t_v_is_within_tolerance_in_arc_length(continuity):
    """The known limit of toppra in s (NOTES.md): after t_v the end term is still flat, so
    dq/ds is small there and the optimum's path speed far above toppra's sd^2 cap; in s toppra
    stays above the optimum at any grid (+39.5 % after a velocity jump, the case a random search
    found; +5 % on a C1 path, the class of the 5 of 200 random C1 rest paths that s leaves
    ``inaccurate``) and is flagged. In arc length dq/dsigma = 1: within tolerance at the first
    pass, inside the limits."""
    from pipeline.core.shapes import c1_a_v, rest_a

    c = dict(q0=3.933448329915023e-42, via=5.0738900392073525, final=8.0, t_v=1.666907984276101,
             t_s=5.0738900392073525, n=256.85370035031764, a=-1.5688306437243797,
             n_v=256.85370035031764, a_v=-6.417824185477603) if continuity == "C0" else \
        dict(q0=0.0, via=60.0, final=62.0, t_v=1.2, t_s=2.0, n=2.8, a=rest_a(2.0, 2.8),
             n_v=13.64, a_v=c1_a_v(1.2, 13.64))
    cls, r, v, a = _retimed_with_own_peaks(c, "s")
    assert cls == continuity
    assert r.status.startswith("inaccurate (+") and not r.ok and math.isnan(r.duration)
    assert r.excess > (0.3 if continuity == "C0" else 0.03)
    assert r.status == f"inaccurate (+{100 * r.excess:.1f} %)"
    assert r.peak_acceleration <= 2.0 * a  # a real motion, just slow
    _, arc, _, _ = _retimed_with_own_peaks(c, "arc")
    assert arc.status == "ok" and arc.passes == 1 and abs(arc.excess) <= 1e-6, arc.status
    assert arc.duration == pytest.approx(r.optimum, rel=1e-6)
    assert arc.peak_velocity <= v * (1 + 1e-6) and arc.peak_acceleration <= a * (1 + 1e-6)
    P = arc.evaluate(np.linspace(0.0, arc.duration, 2001))
    assert P[0, 0] == c["q0"] and P[0, -1] == pytest.approx(c["final"], abs=1e-9)
    assert np.max(np.abs(P[1])) <= v * (1 + 1e-6) and np.max(np.abs(P[2])) <= a * (1 + 1e-6)


def test_toppra_waypoints_is_certified_by_its_spline_optimum():
    r = retime_waypoints([0, 1.5, 3], [30, 180, 120], V, A)
    assert r.ok and 0 <= r.excess <= CERT_RTOL
    assert r.optimum == pytest.approx(SPLINE_OPTIMUM, rel=1e-9)


def test_joint_retime_reports_its_convergence():
    """Multi-DOF: no exact optimum; the estimate |T(N/2) / T(N) - 1| (or the lower bound's) is on
    the result and drives the status. One moving joint: the lower bound is the optimum, so the
    true excess is known too."""
    from pipeline.baselines import retime_joint_path

    t = np.linspace(0, 3, 1501)
    W = williams()
    Q = np.stack([W(t), 0.5 * W(t) - 20.0])
    dQ = np.stack([W.deriv()(t), 0.5 * W.deriv()(t)]) * 3
    v, a = np.array([158.229, 100.0]), np.array([283.464, 200.0])
    r = retime_joint_path(t / 3, Q, dQ, v, a)
    assert r.status in TRUSTED and r.ok
    assert 0 <= r.error_estimate <= CERT_RTOL
    assert r.duration >= r.lower_bound * (1 - 1e-3)
    one = retime_joint_path(t / 3, Q[:1], dQ[:1], v[:1], a[:1])
    true_excess = one.duration / one.lower_bound - 1
    # an estimate, not a bound: measured 0.11 % estimated, 0.35 % true (both within tolerance)
    assert one.ok and 0 < true_excess <= CERT_RTOL and one.error_estimate <= CERT_RTOL
    coarse = retime_joint_path(t / 3, Q, dQ, v, a, gridpoints=100, budget=200)
    assert coarse.status.startswith("inaccurate (+") and math.isnan(coarse.duration)


def test_a_sharp_end_can_beat_the_rest_to_rest_optimum():
    """Measured: the planners end at rest; a homotopy with a sharp end (v(t_s) != 0, the
    article's default) may have t_s / T* < 1 even when C1 (1 of 200 random C1 cases)."""
    from pipeline.core.shapes import c1_a_v

    case = dict(q0=79.608594, via=94.14707, final=-175.479122, t_v=4.379005, t_s=5.977107,
                n=35.873294, a=1.944232, n_v=1.921732, a_v=c1_a_v(4.379005, 1.921732))
    rows = _homotopy_rows([case])
    assert rows["continuity"].iloc[0] == "C1" and abs(rows["v_end"].iloc[0]) > 10.0
    assert rows["optimal_path_ratio"].iloc[0] < 1.0


def test_a_velocity_jump_at_t_v_can_beat_every_finite_acceleration_planner():
    """Measured: a C0 homotopy (velocity jump at t_v) may have t_s / T* < 1: the jump is an
    infinite acceleration that no |a|-limited planner can match (9 of 150 random cases)."""
    case = dict(q0=-86.1391, via=81.1828, final=-151.8931, t_v=1.29791, t_s=1.54248, n=5.23065,
                a=-1.15034, n_v=7.20535, a_v=-0.49816)  # found by a random search
    rows = _homotopy_rows([case])
    assert rows["continuity"].iloc[0] == "C0"
    assert rows["optimal_path_ratio"].iloc[0] < 1.0


# --- the registry's contract: every baseline, one result type ----------------------------------

def _registry_cases():
    """Solved cases as the baselines see them: Figure 8's via point under its own peaks, the
    same in limits-first mode, and a point-to-point case."""
    import pandas as pd

    from pipeline import solve_batch
    from pipeline.baselines import baseline_cases
    from pipeline.core.metrics import trajectory_metrics

    nan = np.nan
    rows = pd.DataFrame(dict(
        q0=[30.0, 30.0, 30.0], via=[180.0, 180.0, nan], final=[120.0, 120.0, 120.0],
        t_v=[1.5, 1.5, nan], t_s=[3.0, 3.0, 3.0], n=[81.7467] * 3, a=[2.4] * 3,
        n_v=[1.91, 1.91, nan], a_v=[0.8734, 0.8734, nan], samples=[51] * 3,
        v_max=[nan, 200.0, nan], a_max=[nan, 500.0, nan], j_max=[nan, nan, nan]))
    b = solve_batch({k: rows[k].to_numpy(float) for k in ("q0", "via", "final", "t_v", "t_s", "n",
                                                           "a", "n_v", "a_v")})
    p = b.inputs
    peaks = trajectory_metrics(b.profiles, p["t_v"], p["t_s"], p["q0"], p["via"], p["final"])
    return baseline_cases(rows, b, peaks, np.isfinite(rows["v_max"].to_numpy(float)))


def test_every_registry_baseline_keeps_the_result_contract():
    """Every registered baseline gives one :class:`BaselineResult` per case: ok means a finite
    duration > 0; a profile starts at q0 and ends at the final position; the via time is within
    the motion (and at the via point); extras are the method's declared columns."""
    from pipeline.baselines import BASELINES, BaselineResult

    cases = _registry_cases()
    for name, method in BASELINES.items():
        results = method.results(cases)
        assert len(results) == len(cases), name
        for case, r in zip(cases, results, strict=True):
            assert isinstance(r, BaselineResult), name
            assert set(r.extras) <= set(method.columns), (name, r.extras)
            if case.has_via or name != "williams":
                assert r.ok, (name, r.status)
            if not r.ok:
                assert math.isnan(r.duration), (name, r.status)
                continue
            assert math.isfinite(r.duration) and r.duration > 0, name
            if not method.profile:
                assert r.evaluate([0.0]) is None, name
                continue
            Y = r.evaluate([0.0, r.duration])
            assert Y.shape == (4, 2), name
            assert Y[0] == pytest.approx([case.q0, case.final], abs=1e-6), name
            if case.has_via:
                assert 0.0 <= r.via_time <= r.duration, (name, r.via_time)
                assert r.evaluate([r.via_time])[0, 0] == pytest.approx(case.via, abs=1e-3), name
            else:
                assert math.isnan(r.via_time), name
            t = r.sample_times(11)
            assert t[0] == 0.0 and t[-1] == pytest.approx(r.duration), name
    # limits-first: Williams is stretched to its own shortest duration under the same limits
    w = BASELINES["williams"].results(cases)
    assert w[1].duration != w[0].duration and w[0].duration == 3.0


def test_a_case_without_trajectory_skips_the_per_case_baselines():
    from dataclasses import replace

    from pipeline.baselines import BASELINES, NO_TRAJECTORY

    case = replace(_registry_cases()[0], v_max=np.nan)
    for name, method in BASELINES.items():
        if method.run is not None:
            assert method.results([case])[0].status == NO_TRAJECTORY, name
