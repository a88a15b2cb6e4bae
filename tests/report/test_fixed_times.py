"""The baselines section's "fixed times" part: for a run with the fixed-time baselines
(least_velocity, least_acceleration, least_jerk, min_jerk) the per-case ratios, their
distributions, the least-peak motions drawn and one sentence on what they mean; none for a run
without them.  Real runs through the CLI."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pipeline.baselines.registry import BASELINES
from pipeline.report.sections.designs import _fronts_figure
from pipeline.report.sections.fixed_times import FIXED_TIME, meaning, ratio
from pipeline.report.sections.results import MOVING
from pipeline.verdicts import at_rest, ends_moving
from tests.report.test_verdicts_and_designs import DESIGN, md_table
from tests.support.runs import FIG8_WAYPOINTS, run_and_report
from tests.test_verdicts import FIGURES

FLAGS = "".join(f"{b} = true\n" for b in FIXED_TIME)


def _report(tmp_path, text: str, name: str):
    df, md, _, report = run_and_report(tmp_path, text, name)
    return df, md, report


@pytest.fixture(scope="module")
def fixed(tmp_path_factory):
    return _report(tmp_path_factory.mktemp("fixed"), FIGURES + FLAGS, "figs-fixed")


def test_a_run_without_the_fixed_time_columns_has_no_fixed_times_part(tmp_path):
    study = FIGURES.replace("toppra_path = true\n", "")
    df, md, _ = _report(tmp_path, study, "figs-plain")
    assert not any(f"{b}_ratio" in df for b in FIXED_TIME)
    assert "Fixed times" not in md and "fixed-time" not in md


def test_the_fixed_times_part_holds_every_cases_ratios_and_the_min_jerk_peaks(fixed):
    df, md, out = fixed
    assert "### Fixed times: the least possible peaks at the same times" in md
    table = md_table(md, "Fixed times per case")
    assert list(table["case"]) == list(df["series"])
    for b, col in (("least_velocity", "|v| ratio"), ("least_acceleration", "|a| ratio"),
                   ("least_jerk", "|j| ratio")):
        shown = table[col].tolist()
        for s, x in zip(shown, ratio(df, b), strict=True):
            if np.isinf(x):
                assert s == "unbounded"
            elif np.isfinite(x):
                assert x >= 1 - 1e-3 and float(s.rstrip("x")) == pytest.approx(x, rel=5e-3)
    assert {"min-jerk peak |v|", "min-jerk peak |a|", "min-jerk peak |j|"} <= set(table.columns)
    for name in ("fixed-time-ratios", "fixed-time-profiles"):
        assert (out / "figures" / f"{name}.png").stat().st_size > 5_000


def test_one_plain_sentence_says_what_the_ratios_mean_for_the_study(fixed):
    df, md, _ = fixed
    sentence = meaning(df, FIXED_TIME)
    assert f"**{sentence}**" in md
    assert sentence.startswith("At these waypoints and times a motion exists with ")
    r = ratio(df, "least_acceleration")
    med = float(np.median(r[np.isfinite(r)]))
    assert re.search(rf"{med:.3g}x lower peak acceleration", sentence), sentence


def test_a_design_with_the_bounds_says_its_distance_to_them_and_draws_them_on_its_front(
        tmp_path):
    study = DESIGN.replace("williams = true\n", "williams = true\n" + FLAGS)
    df, md, _ = _report(tmp_path, study, "pp-design-fixed")
    table = md_table(md, "References and best designs")
    status = table.loc[table["role"] == "design", "status"].iloc[0]
    assert status.startswith("best of the homotopy's shapes for the goals (") and \
        "the least possible at these times" in status


PARETO = 'name = "{name}"\n' + FIG8_WAYPOINTS + """\
n = 81.7467
a = 2.4
n_v = 1.91
a_v = 0.8734
[design]
continuity = "C1"
pareto = ["a_peak", "j_peak"]
front_size = 12
generations = 8
[baselines]
""" + FLAGS


def test_a_designs_front_is_drawn_with_the_bounds_as_lines(tmp_path):
    """Figure 8's waypoints, a front of peak |a| against peak |j|: the least |a| possible is a
    vertical line at its bound, the least |j| a horizontal one; the reference's distance to the
    bounds is its status."""
    df, md, _ = _report(tmp_path, PARETO, "pareto-fixed")
    assert "Dashed lines: the least possible peaks at the same times." in md
    fig = _fronts_figure(df)
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if "least" in str(ln.get_label())]
    a_bound = float(df["least_acceleration_bound"].iloc[0])
    j_bound = float(df["least_jerk_bound"].iloc[0])
    assert a_bound == pytest.approx(170.0, rel=2e-3) and j_bound == pytest.approx(412.6, rel=2e-3)
    vertical = [ln.get_xdata()[0] for ln in lines if list(ln.get_ydata()) == [0, 1]]
    horizontal = [ln.get_ydata()[0] for ln in lines if list(ln.get_xdata()) == [0, 1]]
    assert len(lines) == 2 and vertical == [pytest.approx(a_bound, rel=1e-9)]
    assert horizontal == [pytest.approx(j_bound, rel=1e-9)]
    ref = df[df["role"] == "reference"].iloc[0]
    table = md_table(md, "References and best designs")
    status = table.loc[table["role"] == "reference", "status"].iloc[0]
    assert status.startswith(f"|v| {ref['least_velocity_ratio']:.3g}x, "
                             f"|a| {ref['least_acceleration_ratio']:.3g}x the least possible")


def test_the_least_peak_motions_at_the_homotopys_own_end_conditions_do_not_hide_its_end_in_motion(
        fixed):
    """They end as the homotopy does (free here: moving); Williams' and toppra's end at rest,
    so the rows stay marked."""
    df, md, _ = fixed
    assert (df["least_velocity_end_condition"].astype(str) != "").all()
    assert not (at_rest(df, "least_velocity_") == 1).all()
    assert ends_moving(df, [b for b in BASELINES if f"{b}_v_end" in df]).all()
    assert (md_table(md, "Cases: inputs that vary")["end"] == MOVING).all()
