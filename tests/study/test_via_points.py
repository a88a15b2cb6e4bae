"""Studies of k via points through the CLI: the shipped study, its validation and its report."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import pipeline
from pipeline.study.vias import components
from tests.support.runs import ROOT, run_cli

STUDY = ROOT / "studies" / "multi-via.toml"


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("mv")
    run = run_cli("run", str(STUDY), "--data", str(out / "data" / "multi-via"))
    assert run.returncode == 0, run.stderr
    return pd.read_parquet(out / "data" / "multi-via" / "results.parquet"), out


@pytest.mark.slow
def test_the_shipped_multi_via_study_solves_every_case_exactly_as_pipeline_solve(results):
    rows, _ = results
    assert len(rows) == 5 and (rows["status"] == "exact").all()
    for r in rows.to_dict("records"):
        via, t_v, n_v, a_v = ([r[c] for c in components(3) if c.startswith(f"{key}_")]
                              for key in ("via", "t_v", "n_v", "a_v"))
        sol = pipeline.solve(r["q0"], via, r["final"], t_v, r["t_s"], r["n"], r["a"], n_v, a_v)
        assert [r[f"S_v_{j}"] for j in range(3)] == list(sol.S_v)
        assert [r[f"r_{j}"] for j in range(3)] == list(sol.r)
        q = sol.evaluate(np.array([0.0, *t_v, r["t_s"]]))
        np.testing.assert_allclose(q, [r["q0"], *via, r["final"]], rtol=0, atol=1e-9)
        assert np.isnan(r["S_v"]) and np.isnan(r["via"])


@pytest.mark.slow
def test_every_baseline_runs_through_every_via_point(results):
    rows, _ = results
    for name in ("optimal_path", "toppra_path"):
        assert np.isfinite(rows[f"{name}_duration"]).all()
        assert (rows[f"{name}_duration"] < rows["t_s"]).all()
    # toppra on the same path is never faster than the exact optimum of that path
    assert (rows["toppra_path_duration"] >= rows["optimal_path_duration"] * (1 - 1e-6)).all()
    # Williams' polynomial of degree 5 + k at the same times
    assert (rows["williams_status"] == "ok").all() and (rows["williams_ratio"] == 1.0).all()


@pytest.mark.slow
def test_the_report_of_a_multi_via_study_builds(results):
    _, out = results
    run = run_cli("report", "multi-via", "--data", str(out / "data" / "multi-via"),
                  "--out", str(out / "reports"))
    assert run.returncode == 0, run.stderr


@pytest.mark.parametrize("change, where", [
    (("t_v = [0.8, 1.6, 2.4]", "t_v = [0.8, 1.6]"), "via_points.t_v: 2 entries but via has 3"),
    (("t_v = [0.8, 1.6, 2.4]", "t_v = [0.8, 0.7, 2.4]"), "via_points.t_v[1]: t_v[1] = 0.7"),
    (("t_v = [0.8, 1.6, 2.4]", "t_v = [0.8, 1.6, 3.2]"), "via_points.t_v[2]: t_v[2] = 3.2"),
])
def test_bad_via_points_are_one_line_errors_with_exit_2(tmp_path, change, where):
    text = STUDY.read_text()
    assert change[0] in text
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(*change))
    run = run_cli("run", str(bad), "--dry-run")
    assert run.returncode == 2
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"bad.toml: {where}"), run.stderr
