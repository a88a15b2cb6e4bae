"""Metrics, the Williams baseline and the closed-form shape rules."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipeline import DomainError, solve, solve_batch
from pipeline.baselines.williams import EQ27, polynomial_profile, williams_coefficients
from pipeline.core import model, shapes
from pipeline.core.domain import pole_bound
from pipeline.core.metrics import METRICS, step_metrics, trajectory_metrics
from tests.support.strategies import margins, positions, via_cases, zero_slope_bases

KEYS = ["q0", "via", "final", "t_v", "t_s", "n", "a", "n_v", "a_v"]


def batch(cases):
    return solve_batch({k: [c[k] for c in cases] for k in KEYS})


def metrics_of(b):
    p = b.inputs
    return trajectory_metrics(b.profiles, p["t_v"], p["t_s"], p["q0"], p["via"], p["final"])


def two_level_max(fun, lo, hi, m=4001):
    """Max of ``fun`` by a dense grid, then a dense grid on the bracket of its best point."""
    t = np.linspace(lo, hi, m)
    y = fun(t)
    i = int(np.argmax(y))
    t2 = np.linspace(t[max(i - 1, 0)], t[min(i + 1, m - 1)], m)
    return max(y[i], fun(t2).max())


@settings(max_examples=25, deadline=None)
@given(st.lists(via_cases(t_s=st.floats(0.5, 10.0)), min_size=1, max_size=3))
def test_refined_peaks_match_a_two_level_dense_grid(cases):
    """Every refined peak agrees with a two-level dense grid to 1e-9 and is not below it."""
    b = batch(cases)
    m = metrics_of(b)
    assert set(m) == set(METRICS)
    N = len(cases)
    for i, c in enumerate(cases):
        for side, (lo, hi, sd) in {1: (0.0, c["t_v"], "left"),
                                   2: (c["t_v"], c["t_s"], "right")}.items():
            for k, name in ((1, "v"), (2, "a"), (3, "j")):
                def fun(t, k=k, sd=sd, i=i):
                    return np.abs(b.profiles(np.repeat(t[None, :], N, axis=0), sd)[k, i])

                dense = two_level_max(fun, lo, hi)
                got = m[f"{name}_peak_{side}"][i]
                assert got >= dense * (1 - 1e-10)
                assert got <= dense * (1 + 1e-9) + 1e-12
        top = max(c["q0"], c["via"], c["final"])
        assert m["q_max"][i] >= top - 1e-9 * max(1.0, abs(b.S_v[i]), abs(top))


def test_jumps_equal_the_model_and_continuity_classes():
    s = solve(30, 180, 120, 1.5, 3, 81.7467, 2.4, 1.91, shapes.c1_a_v(1.5, 1.91))
    b = batch([dict(q0=30, via=180, final=120, t_v=1.5, t_s=3, n=81.7467, a=2.4, n_v=1.91,
                    a_v=shapes.c1_a_v(1.5, 1.91))])
    m = metrics_of(b)
    assert abs(m["dv_tv"][0]) < 1e-9 * m["v_peak"][0]
    assert m["continuity"][0] == "C1"
    left = s.profile(1.5, side="left")
    right = s.profile(1.5, side="right")
    assert m["da_tv"][0] == pytest.approx(right[2] - left[2], rel=1e-12)


@st.composite
def ruled_cases(draw, rule):
    """A valid via-point case whose via or end term follows a closed-form rule (t_v, t_s > 1.1;
    the zero-slope rules' bases are drawn below their pole limits)."""
    c = draw(via_cases(t_s=st.floats(2.2, 15.0)))
    c["t_v"] = c["t_s"] * draw(st.floats(0.5, 0.95))
    c["a_v"] = float(pole_bound(c["t_v"])) - draw(margins)
    if rule == "c1":
        c["n_v"] = draw(zero_slope_bases(c["t_v"]))
        c["a_v"] = shapes.c1_a_v(c["t_v"], c["n_v"])
    elif rule == "c2":
        c["n_v"], c["a_v"] = shapes.c2_via_shape(c["t_v"])
    elif rule == "rest":
        c["n"] = draw(zero_slope_bases(c["t_s"]))
        c["a"] = shapes.rest_a(c["t_s"], c["n"])
    else:
        c["n"], c["a"] = shapes.rest2_shape(c["t_s"])
    return c


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(["c1", "c2"]).flatmap(lambda rule: st.tuples(st.just(rule),
                                                                      ruled_cases(rule))))
def test_c1_c2_rules_give_zero_jumps(drawn):
    rule, c = drawn
    s = solve(**c)
    dv, da, _ = s.profile(c["t_v"], side="right")[1:] - s.profile(c["t_v"], side="left")[1:]
    amp = max(abs(s.S_v - c["q0"]), 1.0)
    assert abs(dv) <= 1e-8 * amp * (1 + 1 / c["t_v"])
    if rule == "c2":
        assert abs(da) <= 1e-7 * amp * (1 + 1 / c["t_v"]) ** 2


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(["rest", "rest2"]).flatmap(lambda rule: st.tuples(st.just(rule),
                                                                          ruled_cases(rule))))
def test_rest_rules_stop_at_t_s(drawn):
    rule, c = drawn
    s = solve(**c)
    v, acc = s.evaluate(c["t_s"], 1), s.evaluate(c["t_s"], 2)
    amp = max(abs(c["final"] - s.S_v), 1.0)
    assert abs(v) <= 1e-8 * amp
    if rule == "rest2":
        assert abs(acc) <= 1e-7 * amp


def test_rules_raise_domain_error_when_the_pole_bound_is_violated():
    with pytest.raises(DomainError, match="a_v"):
        shapes.c1_a_v(0.8, 2.0)  # t_v < 1: the zero-slope shape is above the bound
    with pytest.raises(DomainError, match="t_s"):
        shapes.rest2_shape(0.9)
    assert shapes.c1_a_v(1.5, 1.91) == pytest.approx(0.8734151, abs=1e-7)  # Figure 8: 0.8734


@settings(max_examples=100, deadline=None)
@given(positions, positions, positions, st.floats(0.3, 10.0), st.floats(0.1, 0.9))
def test_williams_meets_its_seven_conditions(q0, via, final, t_s, u):
    t_v = u * t_s
    c = williams_coefficients(q0, via, final, t_v, t_s)[None]
    Y = polynomial_profile(c, np.array([[0.0, t_v, t_s]]))[:, 0]
    scale = max(1.0, abs(q0), abs(via), abs(final))
    assert Y[0, 0] == pytest.approx(q0, abs=1e-9 * scale)
    assert Y[0, 1] == pytest.approx(via, abs=1e-8 * scale)
    assert Y[0, 2] == pytest.approx(final, abs=1e-8 * scale)
    for k in (1, 2):
        assert abs(Y[k, 0]) <= 1e-8 * scale / t_s**k
        assert abs(Y[k, 2]) <= 1e-7 * scale / t_s**k


def test_williams_is_eq27():
    c = williams_coefficients(30, 180, 120, 1.5, 3)
    np.testing.assert_allclose(c[3:], [282.2222, -265.5556, 85.1852, -9.2181], atol=5e-5)
    np.testing.assert_allclose(c, EQ27, atol=5e-3)  # printed to two decimals


def test_point_to_point_metrics_have_one_side():
    b = solve_batch(dict(q0=[0.0], via=[np.nan], final=[4.0], t_v=[np.nan], t_s=[3.0],
                         n=[2.0], a=[0.0], n_v=[np.nan], a_v=[np.nan]))
    m = metrics_of(b)
    assert np.isnan(m["dv_tv"][0]) and m["continuity"][0] == "-"
    assert np.isnan(m["v_peak_2"][0]) and m["v_peak"][0] == m["v_peak_1"][0]
    assert m["q_max"][0] == pytest.approx(4.0) and m["sign_changes"][0] == 0


def test_oscillation_count():
    """Figure 4's trajectory oscillates (velocity changes sign); Figure 6's does not."""
    f4 = dict(q0=10, via=25, final=62, t_v=2.6, t_s=3, n=1.8, a=1.2, n_v=1.7, a_v=0.05)
    f6 = dict(q0=10, via=25, final=62, t_v=2.6, t_s=3, n=70, a=2.2, n_v=125, a_v=-100)
    m = metrics_of(batch([f4, f6]))
    assert m["sign_changes"][0] >= 1
    assert m["sign_changes"][1] == 0



def test_an_interior_peak_hidden_by_a_boundary_sample_is_found():
    # A design found during a search: q starts flat at q0 = 0 (the best sample on [0, t_v]),
    # dips, and comes back up to 3.07e-7 above q0 at t = 2.3036 between two samples (-1.25e-5
    # sampled). Refining only the best sample reported no overshoot; brute force says 3.07e-7.
    p = {"q0": 0.0, "via": -4.921875, "final": -9.84375, "t_v": 5.125, "t_s": 25.224609375,
         "n_v": 1.5812482098916525, "a_v": 1.4084814647557478, "n": 1.086064563852084,
         "a": -13.871730916330897}
    b = solve_batch({k: np.array([v]) for k, v in p.items()})
    t = np.linspace(0.0, p["t_v"], 2_000_001)
    q = b.profiles(t[None, :], "left")[0, 0]
    brute = float(np.max(q) - p["q0"])
    assert brute > 3e-7
    args = ([p["t_v"]], [p["t_s"]], [p["q0"]], [p["via"]], [p["final"]])
    terms = model.via_point_terms(p["q0"], b.S_v, p["final"], p["t_v"], p["t_s"], p["n"], p["a"],
                                  p["n_v"], p["a_v"])
    for m in (trajectory_metrics(b.profiles, *args), step_metrics(terms, *args)):
        assert m["overshoot_1"][0] == pytest.approx(brute, rel=1e-4)
        assert m["overshoot_1"][0] >= brute
