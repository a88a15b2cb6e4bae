"""The report says what a reader must not miss: where the homotopy is worse than Williams'
polynomial at the same times (the summary and each case's row, with the factor), each method's
end state and a homotopy that ends moving, unbounded peaks as such; and a design study's report
draws its designs against every baseline the study asked for, with every via term's shapes and a
status that says what a design is.  Real runs through the CLI, both renderings read back."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from pipeline.report.blocks import UNBOUNDED, Section, Table, cells, fmt
from pipeline.report.render import render_html, render_markdown
from pipeline.report.sections.designs import BEST
from pipeline.report.sections.results import MOVING
from tests.support.runs import run_and_report
from tests.test_verdicts import FIGURES, PICK_PLACE

DESIGN = PICK_PLACE.replace("n = {{ start = 2.0, stop = 3.0, num = 2 }}", "n = 2.0").replace(
    "williams = true", "williams = true\nruckig = true\ntoppra_path = true") + """\
[design]
continuity = "C1"
rest = "va"
minimize = "j_peak"
population = 8
generations = 10
"""


def _report(tmp_path, text: str, name: str):
    return run_and_report(tmp_path, text, name)


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    return _report(tmp_path_factory.mktemp("figs"), FIGURES, "figs-report")


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    return _report(tmp_path_factory.mktemp("design"), DESIGN, "pp-design")


def md_table(md: str, caption: str) -> pd.DataFrame:
    """The Markdown table whose caption starts with ``caption``, its cells unescaped."""
    m = re.search(r"^\*\*" + re.escape(caption) + r".*?\*\*\n\n((?:\|.*\|\n?)+)", md, flags=re.M)
    assert m, caption
    split = [[c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)[1:-1]]
             for line in m.group(1).strip().splitlines()]
    return pd.DataFrame(split[2:], columns=split[0])


def test_the_summary_says_the_homotopy_is_worse_than_williams_with_the_factor(figures):
    df, md, html, _ = figures
    overview = md.split("## Overview", 1)[1].split("**Provenance**", 1)[0]
    j = float(np.max(df["j_peak"] / df["williams_j_peak"]))
    assert ("**Verdict: The homotopy is WORSE than Williams' polynomial at the same times on "
            "2 of 2 cases: ") in overview
    assert f"|j| up to {j:.3g}x" in overview or f"|j| up to {j:.0f}x" in overview, overview
    assert "<strong>Verdict: The homotopy is WORSE than Williams&#x27; polynomial" in html


def test_each_cases_row_says_where_it_is_worse_and_that_it_ends_moving(figures):
    df, md, _, _ = figures
    table = md_table(md, "Cases: inputs that vary")
    assert list(table["case"]) == list(df["series"])
    for row, (_, r) in zip(table.itertuples(), df.iterrows(), strict=True):
        v = r["v_peak"] / r["williams_v_peak"]
        assert row.verdict.startswith("worse than Williams: ")
        assert f"|v| {v:.3g}x" in row.verdict or f"|v| {v:.0f}x" in row.verdict, row.verdict
        assert row.end == MOVING and row.v_end == fmt(r["v_end"]) and row.a_end == fmt(r["a_end"])
    assert md.count("**⚠ The homotopy is worse than Williams: ") == 2


def test_every_comparison_table_shows_each_methods_end_velocity_and_acceleration(figures):
    df, md, _, _ = figures
    for label in ("fig4", "fig8"):
        r = df[df["label"] == label].iloc[0]
        table = md_table(md, f"{label}: homotopy against the baselines").set_index("method")
        for method, prefix in (("homotopy", ""), ("williams", "williams_"),
                               ("toppra_path", "toppra_path_")):
            assert table.at[method, "v_end (deg/s)"] == fmt(r[f"{prefix}v_end"])
            assert table.at[method, "a_end (deg/s²)"] == fmt(r[f"{prefix}a_end"])
        assert float(table.at["homotopy", "v_end (deg/s)"]) != 0
        assert table.at["williams", "v_end (deg/s)"] in ("0", "≈0")
    against = md_table(md, "Cases against each baseline")
    assert {"williams v_end", "williams a_end", "toppra_path v_end"} <= set(against.columns)


def test_an_infinite_peak_reads_unbounded_in_both_renderings_and_never_inf(figures):
    df = figures[0]
    frame = df[["series", "j_peak", "continuity"]].assign(j_peak=np.inf)
    sections = [Section("s", "s", [Table(cells(frame), "peaks")])]
    for text in (render_markdown("x", sections), render_html("x", sections)):
        assert text.count(UNBOUNDED) == len(df) and not re.search(r"\binf\b|∞", text)
    assert list(cells(frame)["continuity"]) == list(df["continuity"])


def test_a_design_report_draws_every_design_against_every_baseline_the_study_asked_for(design):
    df, md, _, out = design
    assert "### Profiles of the designs" in md
    assert (out / "figures" / "design-1-profiles.png").stat().st_size > 10_000
    design_row = df[df["role"] == "design"].iloc[0]
    table = md_table(md, f"{design_row['problem_id']}, continuity C1").set_index("method")
    assert list(table.index) == ["homotopy", "williams", "toppra_path", "ruckig"]
    assert "Not drawn:" not in md.split("### Profiles of the designs", 1)[1]
    assert table.at["homotopy", "peak |j| (deg/s³)"] == fmt(design_row["j_peak"])


def test_a_design_report_shows_every_via_terms_shapes(design):
    df, md, _, _ = design
    table = md_table(md, "References and best designs")
    for role in ("reference", "design"):
        r = df[df["role"] == role].iloc[0]
        row = table[table["role"] == role].iloc[0]
        for j in range(3):
            for key in ("n_v", "a_v"):
                assert row[f"{key}_{j}"] == fmt(r[f"{key}_{j}"]) not in ("–", "-")
    assert "n_v" not in table.columns  # the one-via columns are NaN for three via points


def test_a_designs_status_says_it_is_the_best_of_the_homotopys_shapes_not_optimal(design):
    df, md, _, _ = design
    table = md_table(md, "References and best designs")
    assert df.loc[df["role"] == "design", "design_status"].eq("optimal").all()
    assert list(table.loc[table["role"] == "design", "status"]) == [BEST]
    assert "| optimal |" not in md
    verdict = table.loc[table["role"] == "design", "verdict"].iloc[0]
    assert verdict.startswith("worse than Williams: ") and "excursion" in verdict


def test_toppras_jumping_acceleration_reads_unbounded_jerk_and_c1_in_a_real_report(design):
    df, md, _, _ = design
    r = df[df["role"] == "design"].iloc[0]
    assert np.isinf(r["toppra_path_j_peak"]) and r["toppra_path_continuity"] == "C1"
    table = md_table(md, f"{r['problem_id']}, continuity C1").set_index("method")
    assert table.at["toppra_path", "peak |j| (deg/s³)"] == UNBOUNDED
    assert table.at["toppra_path", "continuity (weakest t_j)"] == "C1"
    assert 'A peak reads "unbounded" where the derivative below it jumps' in md
