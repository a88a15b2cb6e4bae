"""The model: the unit step, its closed-form derivatives, and the via-point trajectory."""

import math
import warnings

import mpmath
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from pipeline.core import model
from pipeline.core.domain import pole_bound
from tests.support.strategies import bases, margins, via_cases

mpmath.mp.dps = 60


def mp_step(t, T, m, b):
    """The unit step straight from its definition, in 60-digit arithmetic."""
    t, T, m, b = (mpmath.mpf(x) for x in (t, T, m, b))
    g = t + T / t - 1
    return m ** (t - T) * abs(m**T - m**b) / abs(m**g - m**b)


@st.composite
def steps(draw):
    T = draw(st.floats(0.2, 20.0))
    return T, draw(bases), float(pole_bound(T)) - draw(margins), T * draw(st.floats(0.02, 1.0))


@settings(max_examples=150, deadline=None)
@given(steps())
def test_step_matches_definition_and_high_precision_derivatives(case):
    T, m, b, t = case
    P = model.unit_step(t, T, m, b)
    exact = mp_step(t, T, m, b)
    assume(exact > mpmath.mpf("1e-250"))  # deeper values underflow to 0 by design
    assert float(P[0]) == pytest.approx(float(exact), rel=1e-11)
    # derivatives: 60-digit central differences, step 1e-12 (truncation ~1e-24); the scale of
    # the k-th derivative is P (1 + ln(m) T / t**2)**k, so zero crossings do not break the test
    h = mpmath.mpf("1e-12")
    natural = float(exact) * (1.0 + math.log(m) * T / t**2)
    for k in (1, 2, 3):
        fd = float(mpmath.diff(lambda x: mp_step(x, T, m, b), mpmath.mpf(t), k, h=h))
        assert abs(float(P[k]) - fd) <= 1e-9 * (abs(fd) + natural**k / float(exact) ** (k - 1))


@settings(max_examples=100, deadline=None)
@given(steps())
def test_step_ends(case):
    T, m, b, _ = case
    P = model.unit_step(np.array([T, 0.0, -1.0, T * 1.5]), T, m, b)
    assert P[0, 0] == pytest.approx(1.0, rel=1e-13)
    assert np.all(P[:, 1:3] == 0.0)
    assert np.all(P[0, 3] == 1.0) and np.all(P[1:, 3] == 0.0)


@settings(max_examples=100, deadline=None)
@given(steps())
def test_every_derivative_tends_to_zero_at_zero(case):
    T, m, b, _ = case
    t = T * 10.0 ** -np.arange(1.0, 12.0)
    P = np.abs(model.unit_step(t, T, m, b))
    assert np.all(np.isfinite(P))
    assert np.all(P[:, -1] <= 1e-12 * np.maximum(P.max(axis=1), 1.0))
    # and it decays monotonically from some point on
    assert np.all(np.diff(P[:, -5:], axis=1) <= 0)


@pytest.mark.parametrize("n,t_s", [(125.0, 3.0), (1e4, 10.0), (1e4, 3.0), (1.0001, 10.0)])
def test_huge_bases_evaluate_without_warnings(n, t_s):
    t = np.concatenate([[0.0, 1e-300, 1e-12, 1e-6, 0.02], np.linspace(1e-3, t_s, 2001)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Y = model.via_point(t, 30.0, 181.0, 120.0, 0.5 * t_s, t_s, n, 0.0, n, 0.0)
    assert np.all(np.isfinite(Y))
    assert Y[0, 0] == 30.0 and Y[0, -1] == pytest.approx(120.0, rel=1e-12)


@settings(max_examples=100, deadline=None)
@given(via_cases(), st.floats(-500.0, 500.0))
def test_via_trajectory_identity_and_ends(case, S_v):
    """S(t_v) = S_v + r (S_f - S_v) for any S_v, and S(0) = q0, S(t_s) = S_f (every iterate)."""
    c = case
    t = np.array([0.0, c["t_v"], c["t_s"]])
    Y = model.via_point(t, c["q0"], S_v, c["final"], c["t_v"], c["t_s"], c["n"], c["a"],
                        c["n_v"], c["a_v"], order=0)[0]
    r = model.contraction_rate(c["t_v"], c["t_s"], c["n"], c["a"])
    scale = max(1.0, abs(S_v), abs(c["q0"]), abs(c["final"]))
    assert Y[0] == c["q0"]
    assert abs(Y[1] - (S_v + r * (c["final"] - S_v))) <= 1e-12 * scale
    assert abs(Y[2] - c["final"]) <= 1e-12 * scale
    assert 0.0 < r


def test_side_limits_and_jumps():
    args = (30.0, 181.97691847983717, 120.0, 1.5, 3.0, 81.7467, 2.4, 1.91, 0.8734)
    left = model.via_point(1.5, *args, side="left")
    right = model.via_point(1.5, *args, side="right")
    jumps = model.via_jumps(args[0], args[1], args[3], args[7], args[8])
    np.testing.assert_allclose(right[1:] - left[1:], jumps, rtol=1e-12)
    assert left[0] == right[0]
    # the right limit is the limit from the right
    near = model.via_point(1.5 + 1e-9, *args)
    np.testing.assert_allclose(near[1:3], right[1:3], rtol=1e-5)


def test_zeta_matches_printed_formula():
    """eq. (3): zeta = t_s - log_n(|S_f - q0| |n**t_s - n**a|), here in plain float."""
    q0, final, t_s, n, a = -12.0, 30.0, 3.0, 2.5, -1.4
    direct = t_s - math.log(abs(final - q0) * abs(n**t_s - n**a), n)
    assert model.zeta(q0, final, t_s, n, a) == pytest.approx(direct, rel=1e-14)
    assert model.zeta(5.0, 5.0, t_s, n, a) == math.inf
