"""The compiled metrics (pipeline.core.kernels, pipeline.core.metrics.step_metrics) against the numpy
reference (pipeline.core.metrics.trajectory_metrics on BatchSolution.profiles, golden section), the
step's 4th and 5th derivatives against 40-digit differentiation, and the kernel's life cycle
(lazy import, fork)."""

from __future__ import annotations

import json
import multiprocessing
import subprocess
import sys

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline import solve_batch
from pipeline.core import kernels, model
from pipeline.core.domain import (
    INPUTS,
    MOVE_MIN,
    POLE_MARGIN,
    T_MAX,
    T_MIN,
    VIA_INPUTS,
    in_domain,
    pole_bound,
)
from pipeline.core.metrics import METRICS, TARGETS_OF, _step_extrema, step_metrics, trajectory_metrics
from tests.support.runs import ROOT
from tests.support.strategies import domain_cases, invalid_via_cases, point_cases, via_cases

#: Relative agreement of every value metric; times of the position extremes to this times t_s
#: (golden section resolves a time only to ~sqrt(eps) of the peak's width).
REL, TIME_REL = 1e-9, 1e-7
#: Extrema the new path found beyond the reference's (verified genuine), for the record.
IMPROVED: list = []


def batch(cases):
    p = {k: np.array([c.get(k, np.nan) for c in cases], float) for k in INPUTS}
    return solve_batch(p)


def terms_of(b):
    p = b.inputs
    return model.via_point_terms(p["q0"], b.S_v, p["final"], p["t_v"], p["t_s"], p["n"], p["a"],
                                 p["n_v"], p["a_v"])


def both(b, **kw):
    """(reference, new) metrics of a batch."""
    p = b.inputs
    args = (p["t_v"], p["t_s"], p["q0"], p["via"], p["final"])
    with np.errstate(all="ignore"):  # the reference may over/underflow at the domain's corners
        ref = trajectory_metrics(b.profiles, *args, **kw)
    return ref, step_metrics(terms_of(b), *args, **kw)


def rounding_noise(b, i):
    """The model's own rounding next to each extremum of case ``i``: the spread of its
    derivative over +-32 ulps of the extremum's time (as :func:`pipeline.core.metrics._step_extrema`
    finds it), shape (2 sides, 7 targets of :data:`pipeline.core.kernels.TARGETS`).

    Where the step's derivatives cancel (a base within ~1e-8 of 1, near the pole) the float64
    profile is noisy at ~1e-9: golden section picks the highest noise, Newton the root of the
    (noisy) next derivative, both right to this noise."""
    p = b.inputs
    sub = b.subset(np.array([i]))
    t_ext = _step_extrema(terms_of(sub), p["t_v"][i:i + 1], p["t_s"][i:i + 1], 501, 40)[0][0]
    noise = np.zeros((2, 7))
    jitter = 1.0 + 4 * np.finfo(float).eps * np.arange(-8, 9)
    tv = p["t_v"][i] if np.isfinite(p["t_v"][i]) else p["t_s"][i]
    for s, (side, lo, hi) in enumerate((("left", 0.0, tv), ("right", tv, p["t_s"][i]))):
        for e, (k, _) in enumerate(kernels.TARGETS):
            if np.isfinite(t_ext[s, e]):
                t = np.clip(t_ext[s, e] * jitter, lo, hi)  # within the side: no jump at t_v
                noise[s, e] = np.ptp(sub.profiles(t[None], side)[k, 0])
    return noise


#: The extrema (target indices of pipeline.core.kernels.TARGETS) each value metric is made of.
MADE_OF = {"q_max": [0], "q_min": [1], "overshoot": [0, 1], "v_peak": [2], "a_peak": [3],
           "j_peak": [4], "jerk_max": [5], "jerk_min": [6]}


#: The direction in which each extremum metric is better (a larger max, a smaller min).
BETTER = {"q_max": 1, "q_min": -1, "overshoot": 1, "v_peak": 1, "a_peak": 1, "j_peak": 1,
          "jerk_max": 1, "jerk_min": -1}


def genuine(b, i):
    """Is every extremum the new path reports for case ``i`` the model's value at its reported
    time (numpy profiles, to REL and the rounding noise there)?  Then a new extremum beyond the
    reference's is a peak the reference missed between its samples, not an error."""
    p = b.inputs
    sub = b.subset(np.array([i]))
    t_ext, y_ext = _step_extrema(terms_of(sub), p["t_v"][i:i + 1], p["t_s"][i:i + 1], 501, 40)[:2]
    noise = rounding_noise(b, i)
    for s, side in enumerate(("left", "right")):
        for e, (k, sign) in enumerate(kernels.TARGETS):
            t, y = t_ext[0, s, e], y_ext[0, s, e]
            if not np.isfinite(t):
                continue
            v = sub.profiles(np.array([[t]]), side)[k, 0, 0]
            v = abs(v) if sign == 0 else sign * v
            if not abs(v - y) <= REL * abs(y) + 2 * noise[s, e]:
                return False
    return True


def floor_i(floor, i):
    return floor[i] if np.ndim(floor) else floor


def mismatches(b, ref, new):
    """Every metric where the new path differs from the reference: a list of (name, case, ref,
    new).  Values to REL relative, plus the rounding of the sums they are made of (positions: the
    terms' sizes; v, a at the end and the jumps, which cancel to ~0 by design: the peaks; every
    value: the profile's own rounding noise there, :func:`rounding_noise`); continuity and sign
    changes exactly; the time of a position extreme to TIME_REL * t_s, or the extreme attained
    at both times (a plateau: the time is not unique)."""
    p = b.inputs
    q0, c, _, _, _ = terms_of(b)
    size = np.abs(q0) + np.abs(c).sum(axis=1)
    out = []
    for k in METRICS:
        r, n = ref[k], new[k]
        if k in ("continuity", "sign_changes"):
            bad = r != n
        elif k.startswith("t_q_"):
            bad = ~(np.abs(r - n) <= TIME_REL * p["t_s"])
            value = k[2:]  # q_max, q_min: judged with the value below (a missed peak moves it)
            better = BETTER[value] * (new[value] - ref[value]) > REL * np.abs(ref[value]) + 1e-13 * size
            bad &= ~better
            for i in np.flatnonzero(bad):
                side = "right" if n[i] > p["t_v"][i] or r[i] > p["t_v"][i] else "left"
                sub = b.subset(np.array([i]))
                q = sub.profiles(np.array([[r[i], n[i]]]), side)[0, 0]
                if abs(q[0] - q[1]) <= REL * abs(q[1]) + 1e-13 * size[i]:
                    bad[i] = False
        else:
            floor = 1e-13 * size if k.startswith(("q_", "overshoot")) else 0.0
            peak = {"v_end": "v_peak", "a_end": "a_peak", "dv_tv": "v_peak", "da_tv": "a_peak",
                    "dj_tv": "j_peak"}.get(k)
            if peak:
                floor = 1e-12 * np.nan_to_num(new[peak])
            with np.errstate(invalid="ignore"):
                same = (np.abs(r - n) <= REL * np.abs(r) + floor) | (r == n)
            bad = ~(same | (np.isnan(r) & np.isnan(n)))
            base, _, side = k.rpartition("_") if k[-1] in "12" else (k, "", "")
            for i in np.flatnonzero(bad):
                if base in MADE_OF:
                    noise = rounding_noise(b, i)[[int(side) - 1] if side else [0, 1]]
                    bad[i] = abs(r[i] - n[i]) > REL * abs(r[i]) + floor_i(floor, i) \
                        + 2 * noise[:, MADE_OF[base]].max()
                    if bad[i] and BETTER[base] * (n[i] - r[i]) > 0 and genuine(b, i):
                        bad[i] = False  # a peak the reference missed between its samples
                        IMPROVED.append((k, {key: float(v[i]) for key, v in p.items()}, r[i], n[i]))
        out += [(k, int(i), r[i], n[i]) for i in np.flatnonzero(bad)]
    return out


@pytest.fixture(scope="module")
def exp_expm1():
    """The kernel's branch-free ``exp``/``expm1`` over an array (compiled: its bit casts)."""
    import numba

    @numba.njit
    def both(x):
        e, e1 = np.empty_like(x), np.empty_like(x)
        for i in range(x.size):
            e[i], e1[i] = kernels._exp_expm1(x[i])
        return e, e1

    return both


def _ulps(ours, exact):
    """Error in units of the last place of the exact value (subnormals: of the smallest one);
    0 where both are the same infinity."""
    same = ours == exact
    with np.errstate(invalid="ignore"):
        err = np.abs(ours - exact) / np.maximum(np.spacing(np.abs(exact)), 5e-324)
    return np.where(same, 0.0, err)


def test_the_kernels_exp_and_expm1_are_within_2_ulps_of_mpmath_over_their_range(exp_expm1):
    """Over every argument the kernel meets (-1100 .. 710: subnormal and zero results, overflow)
    and densely near 0, where ``expm1`` must keep its relative accuracy; NaN stays NaN."""
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-1100.0, 710.0, 3000), rng.uniform(-1.0, 1.0, 3000),
                        np.geomspace(1e-300, 0.7, 500) * rng.choice([-1.0, 1.0], 500),
                        [0.0, -0.0, -708.4, -745.1, -745.2, -800.0, 709.7, 709.8, 1e4, -1e4]])
    e, e1 = exp_expm1(x)
    mp.mp.dps = 40
    exact = np.array([float(mp.exp(mp.mpf(v))) for v in x])
    exact1 = np.array([float(mp.expm1(mp.mpf(v))) for v in x])
    assert _ulps(e, exact).max() <= 2.0
    assert _ulps(e1, exact1).max() <= 2.0
    assert np.array_equal(np.isinf(e), np.isinf(exact)) and (e >= 0).all()
    e, e1 = exp_expm1(np.array([np.nan]))
    assert np.isnan(e[0]) and np.isnan(e1[0])


@settings(max_examples=40, deadline=None)
@given(st.floats(0.05, 0.95), st.floats(0.2, 20.0), st.floats(1.05, 300.0), st.floats(0.05, 8.0))
def test_the_fourth_and_fifth_derivatives_match_40_digit_differentiation(x, T, m, gap):
    """``unit_step(order=5)`` against mpmath differentiation of ``P`` (docs/model.md, eq. of §2)."""
    b = float(pole_bound(T)) - gap
    t = x * T
    mp.mp.dps = 40
    Tm, mm, bm = mp.mpf(T), mp.mpf(m), mp.mpf(b)

    def P(s):
        return mm ** (s - Tm) * abs(mm**Tm - mm**bm) / abs(mm ** (s + Tm / s - 1) - mm**bm)

    ours = model.unit_step(t, T, m, b, order=5)
    exact = [float(mp.diff(P, mp.mpf(t), k)) for k in range(6)]
    rate = np.log(m) * (1 + T / t**2) + 1 / t  # the scale of d/dt log P: floor at a zero crossing
    for k in range(6):
        assert abs(ours[k] - exact[k]) <= 1e-10 * abs(exact[k]) + 1e-14 * exact[0] * rate**k, k


def test_unit_step_orders_up_to_3_are_unchanged():
    t = np.linspace(0.0, 2.0, 101)
    five = model.unit_step(t, 1.5, 1.91, 0.8734, order=5)
    assert np.array_equal(model.unit_step(t, 1.5, 1.91, 0.8734, order=3), five[:4])
    with pytest.raises(ValueError, match="order = 6"):
        model.unit_step(t, 1.5, 1.91, 0.8734, order=6)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.one_of(via_cases(), point_cases()), min_size=1, max_size=4))
def test_kernel_profiles_equal_the_numpy_model_on_both_sides(cases):
    b = batch(cases)
    p = b.inputs
    q0, c, T, m, bb = terms_of(b)
    L, C = np.log(m), model.log_step_norm(T, m, bb)
    tv = np.where(np.isnan(p["t_v"]), p["t_s"], p["t_v"])
    t = np.concatenate([np.linspace(0.0, 1.0, 41)[None] * tv[:, None],
                        tv[:, None] + np.linspace(0.0, 1.0, 41)[None] * (p["t_s"] - tv)[:, None]],
                       axis=1)
    right = np.where(np.isnan(p["t_v"]), -1.0, tv)  # point to point has no knot
    for side, knot in (("left", np.full(len(cases), -1.0)), ("right", right)):
        ref = b.profiles(t, side, order=5)
        got = kernels.profile(t, q0, c, T, L, bb, C, knot, 5)
        scale = np.abs(ref).max(axis=2, keepdims=True)
        assert np.all(np.abs(got - ref) <= 1e-12 * np.abs(ref) + 1e-13 * scale)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.one_of(via_cases(), point_cases()), min_size=1, max_size=6),
       st.sampled_from([None, 0.37, 2.5]), st.booleans())
def test_compiled_profiles_equal_the_numpy_profiles(cases, unit, via_nan_only):
    """``BatchSolution.profiles(compiled=True)`` (what recordings draw) against the numpy path,
    with a time unit, and for point-to-point cases marked by ``via = NaN`` alone (``t_v`` set)."""
    p = {k: np.array([c.get(k, np.nan) for c in cases], float) for k in INPUTS}
    if via_nan_only:  # a point-to-point case keeps a t_v, as solve_batch allows
        p["t_v"], p["n_v"], p["a_v"] = (np.where(np.isnan(p[k]), v, p[k])
                                        for k, v in (("t_v", 0.5 * p["t_s"]), ("n_v", 2.0),
                                                     ("a_v", 0.0)))
    if unit is not None:
        p.update(t_v=p["t_v"] * unit, t_s=p["t_s"] * unit, time_unit=np.full(len(cases), unit))
    b = solve_batch(p)
    t = np.linspace(0.0, 1.0, 57)[None] * b.inputs["t_s"][:, None]
    ref, got = b.profiles(t), b.profiles(t, compiled=True)
    assert np.array_equal(np.isfinite(ref), np.isfinite(got))
    scale = np.abs(ref).max(axis=2, keepdims=True)
    assert np.all(np.abs(got - ref) <= 1e-12 * np.abs(ref) + 1e-13 * scale)
    m = b.metrics(samples=101)  # and the metrics of such a point-to-point case are one side's
    point = np.isnan(b.inputs["via"])
    assert np.isnan(m["dv_tv"][point]).all() and np.isfinite(m["v_peak"]).all()


def one_by_one_candidates(tt, ys):
    """The candidates of one target by a plain scan, sample by sample: the two strict sampled
    local maxima with the highest vertex estimates (an earlier one wins ties; index 0 where
    there are fewer) and the largest score."""
    M = len(ys)
    v1, i1, v2, i2 = -np.inf, 0, -np.inf, 0
    for j in range(M):
        y = ys[j]
        prev = ys[j - 1] if j > 0 else -np.inf
        nxt = ys[j + 1] if j < M - 1 else -np.inf
        if y < prev or y < nxt or not ((j > 0 and y > prev) or (j < M - 1 and y > nxt)):
            continue
        est = kernels._vertex(tt, ys, j, M)[0]
        if est > v1:
            v2, i2, v1, i1 = v1, i1, est, j
        elif est > v2:
            v2, i2 = est, j
    return (v1, i1, v2, i2, max(ys) if M else -np.inf)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.data())
def test_candidates_in_lanes_equal_a_sample_by_sample_scan(M, data):
    """The SIMD candidate pass (a peak bit per target, then the flagged samples) picks what a
    plain scan picks, on scores with plateaus, ties, -inf (NaN samples) and peaks at the ends."""
    levels = st.sampled_from([-np.inf, -2.0, -1.0, 0.0, 0.5, 1.0, 3.0])
    YS = np.array([data.draw(st.lists(st.one_of(levels, st.floats(-5, 5)), min_size=M,
                                      max_size=M)) for _ in range(7)])
    want = np.array(data.draw(st.lists(st.booleans(), min_size=7, max_size=7)))
    tt = np.cumsum(np.array(data.draw(st.lists(st.floats(0.01, 1.0), min_size=M, max_size=M))))
    best = np.full((7, 5), np.nan)
    kernels._candidates(tt, YS, M, want, np.zeros(M, np.int64), best)
    for e in np.flatnonzero(want):
        assert tuple(best[e]) == one_by_one_candidates(tt, YS[e]), e


@settings(max_examples=60, deadline=None)
@given(st.one_of(via_cases(), point_cases(), domain_cases()), st.floats(1e-6, 0.3),
       st.floats(0.01, 1.0), st.sampled_from([1.0, -1.0]))
def test_a_flat_start_skipped_by_the_refinement_has_nothing_above_its_sample(case, hi, lo, sign):
    """Where the refinement takes a position bracket for flat (``kernels._flat``: the terms that
    could raise the score below q0's rounding), no time in it scores above ``sign * q0``:
    checked on 4001 times by the pointwise evaluation, a dense grid towards 0 included."""
    b = batch([case])
    q0, c, T, L, bb, C = kernels.prepared(terms_of(b))
    hi = hi * min(T[0].min(), np.sqrt(T[0].min()))
    lo = lo * hi
    best = sign * q0[0]
    if not kernels._flat(0, sign, hi, best, q0, c, T, L, bb, C):
        return
    t = np.unique(np.concatenate([np.linspace(lo, hi, 2001), np.geomspace(lo, hi, 2000)]))
    q = kernels.profile(t[None], q0, c, T, L, bb, C, np.full(1, 0.0), 3)[0, 0]
    assert (sign * q <= best).all()


@settings(max_examples=80, deadline=None)
@given(st.one_of(via_cases(), point_cases(), domain_cases()), st.floats(1e-7, 0.3),
       st.floats(0.0, 1.0), st.sampled_from([1.0, -1.0]))
def test_a_signed_jerk_start_skipped_by_the_refinement_has_nothing_above_zero(case, hi, lo, sign):
    """Where the refinement skips a jerk bracket at the start (``kernels._signed_start``: every
    term underflowed or of the sign that lowers the score, with a positive third derivative),
    no time in ``(0, hi]`` has ``sign * j > 0``: checked on 4001 times by the pointwise
    evaluation, a dense grid towards 0 included."""
    b = batch([case])
    q0, c, T, L, bb, C = kernels.prepared(terms_of(b))
    hi = hi * min(T[0].min(), np.sqrt(T[0].min()))
    if not kernels._signed_start(0, sign, hi, c, T, L, bb, C):
        return
    lo = max(lo * hi, 1e-12 * hi)
    t = np.unique(np.concatenate([np.linspace(lo, hi, 2001), np.geomspace(lo, hi, 2000)]))
    j = kernels.profile(t[None], q0, c, T, L, bb, C, np.full(1, -1.0), 3)[3, 0]
    assert not (sign * j > 0.0).any()


def test_the_signed_jerk_start_of_figure_8s_family_is_recognized_and_a_real_one_is_not():
    """Figure 8's motion rises first (the via term, c > 0) and its falling end term (c < 0) has
    underflowed at 1.3 ms: no negative jerk there (the jerk minimum's bracket is skipped), but
    there is a positive one (the maximum's is not); at 0.3 s the end term's jerk is alive."""
    b = batch([dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=81.7467, a=2.4,
                    n_v=1.91, a_v=0.8734)])
    args = kernels.prepared(terms_of(b))[1:]
    assert kernels._signed_start(0, -1.0, 0.0013, *args)
    assert not kernels._signed_start(0, 1.0, 0.0013, *args)
    assert not kernels._signed_start(0, -1.0, 0.3, *args)


def test_the_flat_start_of_figure_8s_family_is_recognized_and_a_real_rise_is_not():
    """The rising start of Figure 8's motion (q0 = 30) is flat to rounding up to ~0.02 s and is
    not at 0.3 s; the falling second leg (c < 0) bounds q min, not q max, there."""
    b = batch([dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=5.0, a=1.0, n_v=1.91,
                    a_v=1.0)])
    args = kernels.prepared(terms_of(b))
    assert kernels._flat(0, -1.0, 0.02, -30.0, *args)
    assert not kernels._flat(0, -1.0, 0.3, -30.0, *args)  # q has left 30 by 0.3 s
    assert not kernels._flat(0, -1.0, 0.02, -30.5, *args)  # the sample is not q0


def test_sampled_profiles_equal_the_pointwise_ones_sorted_or_not():
    """The recordings' profiles in SIMD lanes (sorted finite rows) and point by point (a row
    with NaN or out of order) against :func:`pipeline.core.kernels.profile`."""
    b = batch([dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=5.0, a=1.0, n_v=1.91,
                    a_v=1.0)] * 3)
    q0, c, T, L, bb, C = kernels.prepared(terms_of(b))
    t = np.tile(np.linspace(0.0, 3.2, 301), (3, 1))
    t[1, 7] = np.nan
    t[2] = t[2, ::-1]
    got = kernels.sampled(t, q0, c, T, L, bb, C)
    ref = kernels.profile(t, q0, c, T, L, bb, C, np.full(3, -1.0), 3)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    scale = np.abs(np.nan_to_num(ref)).max(axis=2, keepdims=True)
    assert np.all(np.abs(np.nan_to_num(got - ref)) <= 1e-13 * np.abs(np.nan_to_num(ref))
                  + 1e-14 * scale)
    assert np.array_equal(got[:, 1:], ref[:, 1:], equal_nan=True)  # point by point: the same


@settings(max_examples=25, deadline=None)
@given(st.lists(st.one_of(via_cases(), point_cases()), min_size=20, max_size=40))
def test_new_metrics_equal_the_reference_on_random_cases(cases):
    b = batch(cases)
    assert mismatches(b, *both(b)) == []


@settings(max_examples=8, deadline=None)
@given(st.lists(domain_cases(), min_size=30, max_size=30))
def test_new_metrics_equal_the_reference_across_the_numerical_domain(cases):
    b = batch(cases)
    b = b.subset(b.status == "exact")
    assert mismatches(b, *both(b)) == []


def _compare_10000_random_cases():
    """The 10,000 cases of the test below: ``(cases compared, [(metric, case, reference, new)
    for every mismatch])``."""
    found, seen = [], []

    # derandomized: the same 10,000 cases every run of the same code (random hunts over the
    # domain's corners find a jerk peak beyond 1e-9 in roughly one case of several thousand,
    # e.g. one of 1e-303 computed from subnormal steps: NOTES.md, open ends)
    @settings(max_examples=250, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.large_base_example, HealthCheck.data_too_large,
                                     HealthCheck.too_slow])
    @given(st.lists(via_cases(), min_size=20, max_size=20),
           st.lists(domain_cases(), min_size=20, max_size=20))
    def check(ordinary, extreme):
        b = batch(ordinary + extreme)
        b = b.subset(b.status == "exact")
        seen.append(b.S_v.size)
        found.extend((k, {key: float(v[i]) for key, v in b.inputs.items()}, float(r), float(n))
                     for k, i, r, n in mismatches(b, *both(b)))

    check()
    return sum(seen), found


@pytest.mark.slow
def test_new_metrics_equal_the_reference_on_10000_random_cases():
    """Issue 12's acceptance: 10,000 cases, half ordinary (via_cases), half anywhere in the
    numerical domain (domain_cases, the solver's `exact` ones).

    Drawn in a fresh interpreter: hypothesis mixes into its draws the literals of every project
    module imported so far (its "local constants", p = 0.05 a draw), so with derandomize the
    cases depend on which other test modules pytest collected (tests/design/test_time_unit.py
    imports pipeline.design, ...): in this process they were other cases in other runs."""
    code = ("import json\nfrom tests.core.test_kernels import _compare_10000_random_cases as f\n"
            "print(json.dumps(f()))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=1800)
    assert out.returncode == 0, out.stderr
    compared, found = json.loads(out.stdout.strip().splitlines()[-1])
    assert compared >= 9000  # 10,000 drawn, the `exact` ones compared
    assert found == []


def _high_precision_extremum(case, S_v, k, sign, lo, hi, side):
    """max of ``sign * S^(k)`` (|S^(k)| for sign 0) on [lo, hi]: a dense float64 grid for the
    bracket, then 40-digit arithmetic (mpmath differentiation of the closed form, a root of
    ``S^(k+1)`` or the bracket's ends)."""
    b = batch([case])
    t = np.unique(np.concatenate([np.linspace(lo, hi, 20001), hi * np.geomspace(1e-7, 1, 2001)]))
    t = t[(t >= lo) & (t <= hi)]
    y = b.profiles(t[None], side)[k, 0]
    y = np.abs(y) if sign == 0 else sign * y
    i = int(np.argmax(y))
    mp.mp.dps = 40
    f = {key: mp.mpf(case[key]) for key in INPUTS}
    Sv = mp.mpf(S_v)

    def P(s, T, m, bb):
        if s <= 0:
            return mp.mpf(0)  # held at 0 before t = 0
        return m ** (s - T) * abs(m**T - m**bb) / abs(m ** (s + T / s - 1) - m**bb)

    def S(s):
        via = (Sv - f["q0"]) * P(s, f["t_v"], f["n_v"], f["a_v"]) if side == "left" else Sv - f["q0"]
        return f["q0"] + via + (f["final"] - Sv) * P(s, f["t_s"], f["n"], f["a"])

    def score(s):
        v = mp.diff(S, s, k)
        return abs(v) if sign == 0 else sign * v

    a, z = mp.mpf(t[max(i - 1, 0)]), mp.mpf(t[min(i + 1, t.size - 1)])
    best = max(score(a), score(z))
    try:
        r = mp.findroot(lambda s: mp.diff(S, s, k + 1), (a, z), solver="anderson")
        if a <= r <= z:
            best = max(best, score(r))
    except (ValueError, ZeroDivisionError):
        pass
    return float(best)


@settings(max_examples=6, deadline=None)
@given(via_cases(t_s=st.floats(0.5, 10.0)))
def test_new_peaks_hold_against_a_dense_high_precision_reference(case):
    b = batch([case])
    m = step_metrics(terms_of(b), [case["t_v"]], [case["t_s"]], [case["q0"]], [case["via"]],
                     [case["final"]])
    sides = {1: (0.0, case["t_v"], "left"), 2: (case["t_v"], case["t_s"], "right")}
    for s, (lo, hi, side) in sides.items():
        for k, name in ((1, "v"), (2, "a"), (3, "j")):
            exact = _high_precision_extremum(case, b.S_v[0], k, 0, lo, hi, side)
            assert m[f"{name}_peak_{s}"][0] == pytest.approx(exact, rel=1e-10)


#: A design found during a search (tests/core/test_metrics.py): q starts flat at q0 = 0, dips, and
#: comes back up to 3.07e-7 above q0 between two samples.
HIDDEN = {"q0": 0.0, "via": -4.921875, "final": -9.84375, "t_v": 5.125, "t_s": 25.224609375,
          "n_v": 1.5812482098916525, "a_v": 1.4084814647557478, "n": 1.086064563852084,
          "a": -13.871730916330897}
#: A base near 1: a narrow jerk spike within t ~ t_v ln n_v of 0 (docs/model.md, §10).
SPIKE = {"q0": 0.0, "via": 90.0, "final": 60.0, "t_v": 1.0, "t_s": 2.5, "n_v": 1.0086,
         "a_v": 0.5, "n": 2.0, "a": 1.2}


@pytest.mark.parametrize("case", [HIDDEN, SPIKE], ids=["hidden-overshoot", "jerk-spike"])
def test_the_regression_cases_equal_the_reference_and_brute_force(case):
    b = batch([case])
    ref, new = both(b)
    assert mismatches(b, ref, new) == []
    t = np.unique(np.concatenate([np.linspace(0.0, case["t_v"], 400_001),
                                  np.geomspace(1e-9 * case["t_v"], case["t_v"], 40_001)]))
    Y = b.profiles(t[None], "left")[:, 0]
    assert new["overshoot_1"][0] >= max(0.0, Y[0].max() - max(case["q0"], case["via"]))
    assert new["j_peak_1"][0] >= np.abs(Y[3]).max() * (1 - 1e-9)
    assert new["j_peak_1"][0] <= np.abs(Y[3]).max() * (1 + 1e-6)


#: An end term of base n ~ 2.8e243 next to its pole (domain_cases found it): a rises to its
#: peak 1.05 ms before t_s and turns over to -0.86 of it at t_s, between the last two samples.
TURN = {"q0": -45.02597843703493, "via": 3.6024950046382757e-06, "final": 134.96377479990424,
        "t_v": 0.14956861922263506, "t_s": 1.0, "n": 2.821708779955532e+243,
        "a": 0.9999967864447886, "n_v": 8.028687580589292, "a_v": -2831.8969220300696}


@pytest.mark.parametrize("scale", [1.0, 1e-224], ids=["ordinary", "tiny"])
def test_a_peak_of_the_acceleration_where_it_turns_over_between_two_samples_is_found(scale):
    """|a|'s peak between the last two samples, where a changes sign, is above both (the end
    sample the higher): the kernel refined only a's sign at the end sample and reported
    |a(t_s)|, 14 % low.  At positions ~1e-224 the product of two samples' a underflows to -0."""
    case = {**TURN, **{k: TURN[k] * scale for k in ("q0", "via", "final")}}
    b = batch([case])
    assert b.status[0] == "exact"
    ref, new = both(b)
    exact = _high_precision_extremum(case, b.S_v[0], 2, 0, case["t_v"], case["t_s"], "right")
    assert new["a_peak_2"][0] == pytest.approx(exact, rel=1e-10)
    assert new["a_peak_2"][0] > 1.1 * abs(new["a_end"][0])
    assert mismatches(b, ref, new) == []


def test_point_to_point_and_mixed_batches():
    cases = [dict(q0=0.0, final=4.0, t_s=3.0, n=2.0, a=0.0),
             dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=81.7467, a=2.4, n_v=1.91,
                  a_v=0.8734)]
    b = batch(cases)
    ref, new = both(b)
    assert mismatches(b, ref, new) == []
    assert np.isnan(new["v_peak_2"][0]) and new["continuity"][0] == "-"
    assert new["continuity"][1] == "C1"


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(via_cases(), min_size=5, max_size=5), st.sampled_from(sorted(TARGETS_OF)),
       st.booleans())
def test_metrics_of_chosen_targets_equal_the_full_ones_bit_for_bit(cases, name, multi):
    """The design search asks for one or two peaks: each equals the full run's to the bit (a
    target is refined on its own), the peaks no target needs are NaN."""
    b = batch(cases)
    b = b.subset(b.status == "exact")
    if multi:  # the k-via path, with one via point
        b = solve_batch({**{k: v[:, None] if k in VIA_INPUTS else v for k, v in b.inputs.items()}})
    full, some = b.metrics(samples=101, refine=12), b.metrics(samples=101, refine=12, targets=[name])
    assert np.array_equal(np.asarray(some[name], float), np.asarray(full[name], float))
    assert np.array_equal(some["sign_changes"], full["sign_changes"])  # |v| is always searched
    others = [k for k, need in TARGETS_OF.items() if not set(need) & set(TARGETS_OF[name])
              and k != "v_peak"]
    assert all(np.isnan(np.asarray(some[k], float)).all() for k in others)


def test_python_m_pipeline_help_and_importing_the_metrics_do_not_import_numba():
    code = ("import sys, runpy; sys.argv = ['pipeline', '--help']\n"
            "try:\n    runpy.run_module('pipeline', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "import pipeline.core.metrics, pipeline.design.evaluation\n"
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "False"


def _metrics_in_worker(cases):
    b = batch(cases)
    return both(b)[1]


def test_forked_workers_use_the_parents_compiled_kernel():
    kernels.warm_up()
    chunks = [[dict(q0=30.0, via=180.0, final=120.0, t_v=1.5, t_s=3.0, n=n, a=2.4, n_v=1.91,
                    a_v=0.8734)] for n in (10.0, 40.0, 81.7467)]
    with multiprocessing.get_context("fork").Pool(2) as pool:
        got = pool.map(_metrics_in_worker, chunks)
    for cases, m in zip(chunks, got, strict=True):
        want = _metrics_in_worker(cases)
        assert all(np.array_equal(m[k], want[k]) for k in METRICS)


@st.composite
def edge_cases(draw):
    """A domain case with one input moved onto (or one ulp beside) an edge of the domain: a shape
    at its pole margin, ``t_v`` at ``t_s``, a time at ``T_MIN``/``T_MAX``, a base at 1, a move at
    ``MOVE_MIN``, a via point at the final position (``S_v = S_f``), or r near 1."""
    case = dict(draw(domain_cases()))
    ulp = draw(st.sampled_from([-1, 0, 1]))

    def nudge(x):
        return float(x if ulp == 0 else np.nextafter(x, np.inf * ulp))

    edge = draw(st.sampled_from(["a", "a_v", "t_v", "t_s", "n", "n_v", "move", "level", "r=1"]))
    if edge in ("a", "a_v"):
        T = case["t_s" if edge == "a" else "t_v"]
        case[edge] = nudge(pole_bound(T) - POLE_MARGIN * max(1.0, T))
    elif edge == "t_v":
        case["t_v"] = nudge(case["t_s"])
    elif edge == "t_s":
        case["t_s"] = nudge(draw(st.sampled_from([T_MIN, T_MAX])))
    elif edge in ("n", "n_v"):
        case[edge] = nudge(1.0)
    elif edge == "move":
        W = max(abs(case["q0"]), abs(case["final"]), abs(case["via"]))
        case["via"] = nudge(case["q0"] + MOVE_MIN * W)
    elif edge == "level":
        case["via"] = case["final"]
    else:  # a long step that has reached ~1 at t_v: r = 1 to rounding
        case.update(t_v=case["t_s"] * 0.999999, n=1e300, a=-1e6 * max(1.0, case["t_s"]))
    return case


#: How far the compiled closed form may lie from numpy's on any x86-64 CPU, in eps of each
#: value's first-order condition.  The two run the same operations, but the C library's
#: (numba's) and numpy's ``exp``/``log``/``log1p``/``expm1`` may differ in the last bit (numpy
#: runs AVX-512 SIMD code where the CPU has it), so: ``L = ln n`` by an ulp; ``C = ln(1 -
#: exp(-u))``, ``u = (T - b) L``, by ``|C| (1 + u)`` eps (u's ulp, times ``dC/du = 1 / (e^u -
#: 1)``); ``r = exp(h)`` by ``r |dh|``, ``h`` a sum of three logarithms of magnitude ``H``
#: (:func:`_condition`); and ``S_v = (theta_v - r S_f) / (1 - r)`` by ``|S_v - S_f| |dr| / |1 -
#: r|``; the coefficients ``c`` (``S_v - q0``, ``S_f - S_v``) as ``S_v`` plus their own ulps.
#: Measured over 200,000 domain cases (benchmarks/cpu_ulps.py) with numpy's AVX-512 code: at
#: most 0.99 (L), 1.10 (C), 2.07 (S_v) and 1.96 (c) of these units, 0 without it; bound 8.
COND_EPS = 8


def _condition(S_v, S_f, r, L, T, b, C):
    """Per case the scales of first-order rounding (module comment above :data:`COND_EPS`):
    ``(L, C, S_v)``'s, each (N, 2) or (N,).  ``h = A + C_end - B`` with ``A = (1 - t_s / t_v)
    ln n``, ``B = ln r - A - C_end`` (the via time's ``log1mexp``): ``H = |A| + |C_end| + |B| + 1``."""
    u = (T - b) * L
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        A = (1.0 - T[:, 1] / T[:, 0]) * L[:, 1]
        H = np.abs(A) + np.abs(C[:, 1]) + np.abs(np.log(r) - A - C[:, 1]) + 1.0
        S = np.abs(S_v) + np.nan_to_num(np.abs(S_v - S_f) * np.abs(r / (1.0 - r)) * H)
    return np.abs(L), np.nan_to_num(np.abs(C) * (1.0 + np.abs(u))), S


def condition_units(got, want, scale) -> np.ndarray:
    """``|got - want|`` in eps of ``scale`` (0 where equal, NaN equal to NaN)."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    same = (got == want) | (np.isnan(got) & np.isnan(want))
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.abs(got - want) / (np.finfo(float).eps * scale)
    return np.where(same, 0.0, d)


def closed_form_differences(ok, S_v, terms, p) -> dict:
    """``kernels.solved_one_via``'s outputs against ``in_domain`` + ``solve_batch`` +
    ``kernels.prepared`` of the cases ``p``: the domain test and statuses asserted equal, the
    copies of the inputs (``q0``, ``T``, ``b``) bit for bit; returns the largest differences of
    ``L``, ``C``, ``S_v`` and ``c`` in :func:`condition_units` (empty where nothing is ok)."""
    inside = in_domain(p)
    exact = np.zeros(ok.shape, bool)
    assert not ok[~inside].any()
    if not inside.any():
        return {}
    b = solve_batch({k: v[inside] for k, v in p.items()}, checked=True)
    exact[np.flatnonzero(inside)[b.status == "exact"]] = True
    exact &= ~np.isnan(p["via"])  # point to point there: not a one-via case, never ok
    assert np.array_equal(ok, exact)
    if not exact.any():
        return {}
    bb = b.subset((b.status == "exact") & ~np.isnan(b.inputs["via"]))
    q0, c, T, L, b_, C = kernels.prepared(bb.terms())
    for got, want in ((terms[0], q0), (terms[2], T), (terms[4], b_)):  # copies
        assert np.array_equal(got[ok], want, equal_nan=True)
    dL, dC, dS = _condition(bb.S_v, bb.inputs["final"], bb.r, L, T, b_, C)
    return {"L": condition_units(terms[3][ok], L, dL).max(),
            "C": condition_units(terms[5][ok], C, dC).max(),
            "S_v": condition_units(S_v[ok], bb.S_v, dS).max(),
            "c": condition_units(terms[1][ok], c, dS[:, None] + np.abs(c)).max()}


@settings(max_examples=150, deadline=None)
@given(st.lists(st.one_of(domain_cases(), via_cases(), edge_cases(),
                          invalid_via_cases().map(lambda x: x[0])), min_size=1, max_size=12))
def test_the_compiled_closed_form_is_solve_batch_to_a_few_ulps(cases):
    """The design search's compiled pass (:func:`pipeline.core.kernels.solved_one_via`): the same
    domain test and statuses as ``in_domain`` + ``solve_batch``, its S_v and prepared terms
    those of the metrics' ``prepared`` to :data:`COND_EPS` eps of their condition, inside the
    domain, on its edges and outside it, on any CPU."""
    p = {k: np.array([float(c[k]) for c in cases]) for k in INPUTS}
    ok, S_v, *terms = kernels.solved_one_via(*(p[k] for k in INPUTS))
    worst = closed_form_differences(ok, S_v, terms, p)
    assert all(d <= COND_EPS for d in worst.values()), worst
