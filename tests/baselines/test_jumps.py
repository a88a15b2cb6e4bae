"""Baselines' metrics see the jumps of their own motions (real toppra and ruckig solves).

toppra's acceleration jumps at its grid (unbounded jerk, C1), ruckig's jerk-limited phases keep a
finite jerk, Williams' polynomial its exact jerk cost.
"""

import numpy as np
import pandas as pd
import pytest
from numpy.polynomial import Polynomial

from pipeline.baselines import BASELINES
from pipeline.baselines.columns import baseline_columns
from tests.baselines.test_time_optimal import _registry_cases

#: Figure 8 under the homotopy's own peaks (j_max = its j_peak), the same limits-first under
#: |v| <= 200, |a| <= 500 and no jerk limit, and a point-to-point case.
NAMES = ("williams", "toppra_path", "toppra_waypoints", "ruckig", "ruckig_velocity", "ruckig_stop")


@pytest.fixture(scope="module")
def solved():
    cases = _registry_cases()
    for c in cases[:1] + cases[2:]:  # a jerk limit: the homotopy's own peak
        c.j_max = 3000.0
    rows = pd.DataFrame([c.row for c in cases])
    cols, _ = baseline_columns(cases, rows, NAMES, False)
    results = {name: BASELINES[name].results(cases) for name in NAMES}
    return cases, cols, results


def test_a_toppra_retiming_has_unbounded_jerk_and_jerk_cost_and_is_c1(solved):
    cases, cols, results = solved
    for name in ("toppra_path", "toppra_waypoints"):
        assert list(cols[f"{name}_status"]) == ["ok"] * 3, name
        assert list(cols[f"{name}_continuity"]) == ["C1"] * 3, name
        assert np.all(cols[f"{name}_j_peak"] == np.inf), name
        assert np.all(cols[f"{name}_jerk_cost"] == np.inf), name
        assert np.all(np.isfinite(cols[f"{name}_a_peak"])), name
        assert np.all(cols[f"{name}_a_peak"] <= np.array([c.a_max for c in cases]) * (1 + 1e-6))
        r = results[name][0]
        left, right = r.evaluate(r.knots, "left"), r.evaluate(r.knots, "right")
        assert np.max(np.abs(right[2] - left[2])) > 0.1 * cols[f"{name}_a_peak"][0]
        assert np.max(np.abs(right[1] - left[1])) <= 1e-9 * cols[f"{name}_v_peak"][0]


def test_toppras_knot_limits_are_the_limits_of_its_pieces(solved):
    for name in ("toppra_path", "toppra_waypoints"):
        r = solved[2][name][0]
        h = 1e-9 * r.duration
        inner = r.knots[(r.knots > 2 * h) & (r.knots < r.duration - 2 * h)]
        scale = np.array([[1.0], [200.0], [500.0], [1.0]])
        for side, dt in (("left", -h), ("right", h)):
            near = r.evaluate(inner + dt)
            exact = r.evaluate(inner, side)
            assert np.all(np.abs(near[:3] - exact[:3]) <= 1e-5 * scale[:3]), (name, side)


def test_ruckig_with_a_jerk_limit_is_c2_its_peak_jerk_the_limit_and_its_jerk_cost_exact(solved):
    cases, cols, results = solved
    for name in ("ruckig", "ruckig_velocity", "ruckig_stop"):
        for i in (0, 2):
            r = results[name][i]
            assert cols[f"{name}_continuity"][i] == ("C2" if i == 0 else "-"), name
            assert cols[f"{name}_j_peak"][i] == pytest.approx(3000.0, rel=1e-12), name
            ends = np.concatenate([[0.0], r.knots, [r.duration]])
            j = r.evaluate((ends[1:] + ends[:-1]) / 2)[3]  # constant on each phase
            exact = float(np.sum(j**2 * np.diff(ends)))
            assert cols[f"{name}_jerk_cost"][i] == pytest.approx(exact, rel=1e-12), name
            assert abs(cols[f"{name}_v_end"][i]) <= 1e-9 * cols[f"{name}_v_peak"][i]
            assert abs(cols[f"{name}_a_end"][i]) <= 1e-9 * cols[f"{name}_a_peak"][i]


def test_ruckig_without_a_jerk_limit_jumps_in_acceleration(solved):
    _, cols, _ = solved
    for name in ("ruckig", "ruckig_velocity", "ruckig_stop"):
        assert cols[f"{name}_continuity"][1] == "C1", name
        assert cols[f"{name}_j_peak"][1] == np.inf and cols[f"{name}_jerk_cost"][1] == np.inf


def test_williams_keeps_a_finite_jerk_and_its_closed_form_jerk_cost(solved):
    _, cols, results = solved
    for i in (0, 1):
        r = results["williams"][i]
        j = Polynomial(r.coefficients).deriv(3)
        exact = float((j * j).integ()(r.duration - r.center) - (j * j).integ()(-r.center))
        assert cols["williams_continuity"][i] == "C2"
        assert np.isfinite(cols["williams_j_peak"][i])
        assert cols["williams_jerk_cost"][i] == pytest.approx(exact, rel=1e-12)
    assert cols["williams_j_peak"][0] == pytest.approx(1693.3333333333, rel=1e-10)  # eq. 27's
