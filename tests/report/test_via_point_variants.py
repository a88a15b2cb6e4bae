"""Recordings and the report of k > 1 via points: a fixed-point variant of the shipped 3-via
study through the CLI, its traces read back with Rerun's reader (a series per S_v[j]), its
report's figures drawn through every waypoint and rendered in headless Chromium."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipeline import recording as R
from pipeline.report.sections.figures import _profiles_figure, case_title
from pipeline.study.vias import via_count
from tests.report.test_any_study import rendered
from tests.support.runs import ROOT, run_cli

STUDY = ROOT / "studies" / "multi-via.toml"
K = 3


@pytest.fixture(scope="module")
def fixed_point_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mvfp")
    text = STUDY.read_text().replace('name = "multi-via"', 'name = "multi-via-fp"')
    study = tmp / "multi-via-fp.toml"
    study.write_text(text + '\n[solver]\nmethod = "fixed-point"\n')
    run = run_cli("run", study, "--data", tmp / "run", "--workers", "2")
    assert run.returncode == 0, run.stderr
    report = run_cli("report", "multi-via-fp", "--data", tmp / "run", "--out", tmp / "report")
    assert report.returncode == 0, report.stderr
    return {"results": pd.read_parquet(tmp / "run" / "results.parquet"),
            "files": sorted((tmp / "run" / "recordings").glob("*.rrd")),
            "html": tmp / "report" / "index.html", "md": (tmp / "report" / "report.md").read_text()}


@pytest.mark.slow
def test_every_fixed_point_case_converges_and_records_a_trace_series_per_via_point(fixed_point_run):
    rows, files = fixed_point_run["results"], fixed_point_run["files"]
    assert len(rows) == 5 and (rows["status"] == "converged").all(), rows["message"].tolist()
    rec = R.read_recording(files)
    traces = rec[rec["timeline"] == "iteration"]
    want = {*(f"{q}[{j}]" for q in ("S_v", "zeta_v", "residual", "log10_abs_residual")
              for j in range(K)), "zeta"}
    for r in rows.to_dict("records"):
        mine = traces[traces["case_id"] == r["case_id"]]
        assert set(mine["quantity"]) == want
        for j in range(K):
            s = mine[mine["quantity"] == f"S_v[{j}]"].sort_values("index")
            assert len(s) == r["iterations"] + 1  # the start and every step
            assert s["value"].iloc[-1] == r[f"S_v_{j}"]  # traces are float64, bit for bit
            res = mine[mine["quantity"] == f"residual[{j}]"].sort_values("index")["value"]
            assert abs(res.iloc[-1]) <= abs(res.iloc[0])
    # via point j's series sit under /convergence/S_v, in the S_v view, named by S_v[j]
    batches, _ = R.read_batches(files)
    sv = [b for b in batches if b.kind == "trace" and b.quantity.startswith("S_v[")]
    assert {b.entity.split("/")[2] for b in sv} == {"S_v"}
    assert all(n.endswith(f"({b.quantity})") for b in sv for n in b.names)


@pytest.mark.slow
def test_the_closed_form_recording_holds_profiles_through_every_waypoint(tmp_path):
    run = run_cli("run", STUDY, "--data", tmp_path / "run", "--workers", "1")
    assert run.returncode == 0, run.stderr
    rows = pd.read_parquet(tmp_path / "run" / "results.parquet")
    rec = R.read_recording(sorted((tmp_path / "run" / "recordings").glob("*.rrd")))
    assert (rec["timeline"] == "time").all()  # closed form: no trace
    pos = rec[(rec["quantity"] == "position") & (rec["method"] == "homotopy")]
    for r in rows.to_dict("records"):
        p = pos[pos["case_id"] == r["case_id"]]
        for j in range(K):  # sampled at every t_j (left limits), float32 rounding
            at = p[p["index"] == round(r[f"t_v_{j}"] * 1e9)]
            assert len(at) >= 1  # a t_j on the uniform grid is sampled twice
            np.testing.assert_allclose(at["value"], r[f"via_{j}"], rtol=1e-6)


def _waypoints(row: dict):
    fig = _profiles_figure(case_title(row, "x"), {}, row, [])
    axs = fig.axes
    dots = [ln for ln in axs[0].lines if ln.get_marker() == "o"]
    dashed = [[ln.get_xdata()[0] for ln in ax.lines if ln.get_linestyle() == "--"] for ax in axs]
    return dots, dashed


@pytest.mark.slow
def test_the_report_draws_every_waypoint_and_a_dashed_line_at_every_via_time(fixed_point_run):
    rows = fixed_point_run["results"]
    for r in rows.to_dict("records"):
        assert via_count(r) == K
        dots, dashed = _waypoints(r)
        times = [r[f"t_v_{j}"] for j in range(K)]
        assert len(dots) == 1
        np.testing.assert_array_equal(dots[0].get_xdata(), [0.0, *times, r["t_s"]])
        np.testing.assert_array_equal(dots[0].get_ydata(),
                                      [r["q0"], *(r[f"via_{j}"] for j in range(K)), r["final"]])
        assert dashed == [times] * 4  # on every panel
    one = {"q0": 0.0, "via": 40.0, "t_v": 0.8, "final": 20.0, "t_s": 3.2, "n": 3.0, "a": 0.0,
           "n_v": 3.0, "a_v": 0.0}
    dots, dashed = _waypoints(one)  # one via point: as before
    np.testing.assert_array_equal(dots[0].get_xdata(), [0.0, 0.8, 3.2])
    assert dashed == [[0.8]] * 4


@pytest.mark.slow
def test_the_report_names_every_via_time_and_continuity_and_renders_without_errors(fixed_point_run):
    rows, md = fixed_point_run["results"], fixed_point_run["md"]
    page = rendered(fixed_point_run["html"])
    assert not page["console"], page["console"]
    profiles = [f for f in page["figures"] if f["id"].startswith("fig-case-")]
    assert len(profiles) == len(rows) and all(f["w"] > 0 for f in profiles)
    for j, t in enumerate((0.8, 1.6, 2.4)):  # each case's title and caption name every t_j
        assert md.count(f"at t_{j + 1} {t} s") >= len(rows)
    assert "q0 0° → S_f" not in md  # no case drawn point-to-point
    cases = next(t for t in page["tables"] if t["caption"].startswith("Cases: inputs that vary"))
    assert "a_v_1" in cases["head"]
    assert [f"continuity_{j}" in cases["head"] for j in range(K)] == [True] * K
    col = cases["head"].index("a_v_1")
    np.testing.assert_allclose(sorted(float(row[col]) for row in cases["rows"]),
                               np.linspace(-0.4, 0.4, 5), atol=1e-12)
    per_case = [t for t in page["tables"] if "homotopy against the baselines" in t["caption"]]
    assert len(per_case) == len(rows)
    assert all(f"continuity at t_{j + 1}" in t["head"] for t in per_case for j in range(K))
