"""Verdicts: where the homotopy is worse than Williams' polynomial at the same times, by the
factor its results table holds, and where it ends moving while the baselines end at rest; said
by the run's last lines on the command line."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from pipeline.rundir import read_results
from pipeline.verdicts import (
    COMPARED,
    WORSE,
    at_rest,
    case_verdicts,
    ends_moving,
    factor_text,
    factors,
    run_lines,
    run_verdict,
)
from tests.support.runs import run_cli

#: The pick-and-place of issue 25 (3 via points, C1 rule, at rest): it swings far past its
#: waypoints where Williams' polynomial through the same waypoints at the same times does not.
PICK_PLACE = """\
name = "{name}"
[inputs]
q0 = 0.0
final = 15.0
t_s = 4.2
n = {{ start = 2.0, stop = 3.0, num = 2 }}
a = "rest"
[via_points]
via = [35.0, 90.0, 60.0]
t_v = [1.2, 2.2, 3.2]
n_v = 3.0
a_v = "c1"
[baselines]
williams = true
"""
#: The article's Figs. 4 and 8 (one via point): both end moving; toppra's and Williams' motions
#: end at rest.
FIGURES = """\
name = "{name}"
[inputs]
t_s = 3.0
[zip.figure]
label = ["fig4", "fig8"]
q0 = [10.0, 30.0]
via = [25.0, 180.0]
final = [62.0, 120.0]
t_v = [2.6, 1.5]
n = [1.8, 81.7467]
a = [1.2, 2.4]
n_v = [1.7, 1.91]
a_v = [0.05, 0.8734]
[baselines]
williams = true
toppra_path = true
"""


def _run(tmp_path, text: str, name: str):
    study = tmp_path / f"{name}.toml"
    study.write_text(text.format(name=name))
    r = run_cli("run", study, "--data", tmp_path / name, "--workers", "1", "--no-recordings")
    assert r.returncode == 0, r.stderr
    return r, read_results(tmp_path / name), tmp_path / name


@pytest.fixture(scope="module")
def pick_place(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("pp"), PICK_PLACE, "pp-verdict")


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("figs"), FIGURES, "figs-verdict")


def test_the_runs_last_line_says_the_homotopy_is_worse_than_williams_with_the_factor(pick_place):
    r, df, _ = pick_place
    last = r.stdout.strip().splitlines()[-1]
    assert last.startswith("pp-verdict: the homotopy is WORSE than Williams' polynomial at the "
                           "same times on 2 of 2 cases: "), last
    largest = float(np.max(df["j_peak"] / df["williams_j_peak"]))
    assert largest > 100  # the swing: |j| two orders of magnitude above Williams'
    shown = re.search(r"\|j\| up to ([\d.]+)x", last)
    assert shown and float(shown.group(1)) == pytest.approx(largest, rel=5e-3), last
    # with several via points the overshoot is compared as the excursion beyond the waypoints
    assert "excursion up to" in last and "overshoot" not in last


def test_a_factor_is_the_homotopys_metric_over_williams_where_it_is_worse(pick_place, figures):
    for _, df, _ in (pick_place, figures):
        f = factors(df, "williams")
        solved = df["williams_status"].eq("ok") & df["status"].isin(("exact", "converged"))
        for m, _, _ in COMPARED[1:]:  # the peaks (overshoot: the excursion, or none at all)
            ratio = df[m] / df[f"williams_{m}"]
            worse = solved & (ratio > WORSE)
            np.testing.assert_allclose(f.loc[worse, m], ratio[worse], rtol=1e-12)
            assert f.loc[~worse, m].isna().all()


def test_swapping_the_two_motions_turns_every_worse_metric_into_one_not_worse(figures):
    """The same rows with the homotopy's and Williams' metrics exchanged: where one was worse
    by a factor the other is not worse, and a verdict never names both directions."""
    _, df, _ = figures
    cols = [c for m, _, _ in COMPARED for c in (m, f"williams_{m}")] + ["q_max", "q_min",
                                                                       "williams_q_max",
                                                                       "williams_q_min"]
    swapped = df.copy()
    for c in cols:
        other = c.removeprefix("williams_") if c.startswith("williams_") else f"williams_{c}"
        swapped[c] = df[other]
    f, g = factors(df, "williams"), factors(swapped, "williams")
    for m, _, _ in COMPARED:
        assert not (f[m].notna() & g[m].notna()).any(), m
    assert case_verdicts(df, ["williams"]).str.startswith("worse than Williams: ").any()


def test_a_case_verdict_lists_the_worse_metrics_largest_factor_first(figures):
    _, df, _ = figures
    fig4 = df.index[df["label"] == "fig4"][0]
    text = case_verdicts(df, ["williams"])[fig4]
    factors_shown = [float(x) for x in re.findall(r" ([\d.]+)x", text)]
    assert factors_shown == sorted(factors_shown, reverse=True) and len(factors_shown) >= 3, text
    j = df.at[fig4, "j_peak"] / df.at[fig4, "williams_j_peak"]
    assert f"|j| {j:.0f}x" in text or f"|j| {j:.3g}x" in text, text


def test_factor_text_reads_unbounded_and_none_plainly():
    assert factor_text(np.inf, np.inf, "|j|", "deg/s³") == "|j| unbounded"
    assert factor_text(np.inf, 138.5, "overshoot", "deg") == "overshoot 138 deg vs none"
    assert factor_text(13.2, 1.0, "|j|", "deg/s³", up_to=True) == "|j| up to 13x"
    assert factor_text(5.24, 1.0, "overshoot", "deg") == "overshoot 5.24x"


def test_an_unbounded_homotopy_peak_against_a_finite_one_is_worse_without_a_number(figures):
    """A homotopy whose acceleration jumps has unbounded |j| (its metric ``inf``): worse than
    any finite peak, said as "unbounded"."""
    _, df, _ = figures
    d = df.copy()
    d["j_peak"] = np.inf
    f = factors(d, "williams")
    assert np.isinf(f["j_peak"]).all()
    assert case_verdicts(d, ["williams"]).str.contains(r"\|j\| unbounded").all()


def test_the_figures_end_moving_while_the_baselines_end_at_rest(figures):
    r, df, out = figures
    assert (at_rest(df) == 0).all()
    assert (at_rest(df, "williams_") == 1).all() and (at_rest(df, "toppra_path_") == 1).all()
    assert ends_moving(df, ["williams", "toppra_path"]).all()
    v = np.abs(df["v_end"].to_numpy(float))
    last = r.stdout.strip().splitlines()[-1]
    assert last == (f"figs-verdict: the homotopy ends moving (|v_end| {v.min():.3g} to "
                    f"{v.max():.3g} deg/s) on 2 cases where the baselines end at rest"), last
    lines = r.stdout.strip().splitlines()
    assert [f"figs-verdict: {x}" for x in run_lines(out)] == lines[-2:]


def test_a_run_without_williams_has_no_verdict_on_it(figures):
    _, df, _ = figures
    assert run_verdict(df, ["toppra_path"]) == []
    none = pd.Series([""] * len(df), index=df.index)
    pd.testing.assert_series_equal(case_verdicts(df, ["toppra_path"]), none,
                                   check_dtype=False)
