"""Recordings and the report of k = 3 via points, end to end: a study (both solvers, a shape
axis over the second term, C1 at the third) run through the CLI, its .rrd files read back with
Rerun's reader (every t_j once from each side, the waypoints as points, a trace per S_j, the
info per via point) and its report rendered in headless Chromium (every rate r_j in the
convergence table, every waypoint marked in the figures, the numbers those of the parquet)."""

from __future__ import annotations

import base64
import io
import re

import matplotlib
import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from PIL import Image
from rerun.chunk import RrdReader

import pipeline
from pipeline import recording as R
from pipeline.core.domain import INPUTS, pole_bound
from pipeline.report.plots import STYLE, png
from pipeline.report.run import load_run, profile_inputs
from pipeline.report.sections.figures import _baseline_notes, _profiles_figure, case_title, profile_baselines
from pipeline.run.cases import case_profiles
from pipeline.study.vias import component
from tests.core.test_via_points import multi_cases
from tests.report.test_any_study import number, rendered
from tests.support.runs import run_cli

K = 3
STUDY = """\
name = "mv-report"
description = "3 via points, the second term's shape swept, both solvers"
[inputs]
q0 = 0.0
final = 20.0
t_s = 3.2
n = 3.0
a = 0.0
[via_points]
via = [40.0, 100.0, 80.0]
t_v = [0.8, 1.6, 2.4]              # 0.8 and 1.6 on the 201-sample grid, 2.4 one ulp off it
n_v = 3.0
a_v = [0.0, { start = -0.4, stop = 0.4, num = 3 }, "c1"]
[solver]
method = ["closed-form", "fixed-point"]
[sampling]
samples = 201
[baselines]
optimal_path = true
toppra_path = true
"""


@pytest.fixture(scope="module")
def mv_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mvreport")
    (tmp / "mv-report.toml").write_text(STUDY)
    run = run_cli("run", tmp / "mv-report.toml", "--data", tmp / "run", "--workers", "2")
    assert run.returncode == 0, run.stderr
    report = run_cli("report", "mv-report", "--data", tmp / "run", "--out", tmp / "report")
    assert report.returncode == 0, report.stderr
    files = sorted((tmp / "run" / "recordings").glob("*.rrd"))
    return {"dir": tmp / "run", "results": pd.read_parquet(tmp / "run" / "results.parquet"),
            "files": files, "samples": R.read_recording(files),
            "html": tmp / "report" / "index.html"}


def _ns(t) -> np.ndarray:
    return np.trunc(np.asarray(t, float) * 1e9)  # Rerun's duration timeline: ns, truncated


def _solution(r: dict):
    return pipeline.solve(r["q0"], [r[f"via_{j}"] for j in range(K)], r["final"],
                          [r[f"t_v_{j}"] for j in range(K)], r["t_s"], r["n"], r["a"],
                          [r[f"n_v_{j}"] for j in range(K)], [r[f"a_v_{j}"] for j in range(K)])


@pytest.mark.slow
def test_every_via_time_is_recorded_once_from_each_side_and_no_other_time_twice(mv_run):
    rows, rec = mv_run["results"], mv_run["samples"]
    assert len(rows) == 6 and rows["status"].isin(["exact", "converged"]).all()
    hom = rec[rec["method"] == "homotopy"]
    for r in rows.to_dict("records"):
        s = _solution(r)
        at = _ns([r[f"t_v_{j}"] for j in range(K)])
        for d, quantity in enumerate(R.DERIVATIVES):
            got = hom[(hom["case_id"] == r["case_id"]) & (hom["quantity"] == quantity)]
            index = got["index"].to_numpy()
            counts = pd.Series(index).value_counts()
            assert set(counts[counts > 1].index) == set(at) and (counts[at] == 2).all()
            assert len(got) == r["samples"] + K  # the grid, its copies of t_j dropped, 2 K
            for j, ns in enumerate(at):
                t_j = r[f"t_v_{j}"]
                want = [float(s.evaluate(t_j, d, side=side)) for side in ("left", "right")]
                np.testing.assert_allclose(got.loc[got["index"] == ns, "value"], want,
                                           rtol=2.0**-23, atol=1e-9)  # float32, left first
    # the C0 jump in velocity at t_1 is drawn vertically; C1 at t_3: no jump there
    r = rows.iloc[0]
    v = hom[(hom["case_id"] == r["case_id"]) & (hom["quantity"] == "velocity")]
    jumps = [np.ptp(v.loc[v["index"] == ns, "value"]) for ns in _ns([r[f"t_v_{j}"] for j in range(K)])]
    assert jumps[0] > 1.0 and jumps[2] < 1e-4 * v["value"].abs().max()
    assert list(rows["continuity_2"].unique()) == ["C1"]


@settings(max_examples=25, deadline=None)
@given(multi_cases(), st.sampled_from([11, 51, 201]), st.data())
def test_a_recorded_profile_has_each_t_j_once_from_each_side_on_or_off_the_grid(case, samples, data):
    """Any k via points, their times on the uniform sampling grid or not (the chunk solver's
    recordings, :func:`pipeline.run.cases.case_profiles`, without writing a file)."""
    k, t_s = len(case["via"]), case["t_s"]
    if data.draw(st.booleans(), "on the grid"):  # move every t_j to a grid point
        steps = data.draw(st.lists(st.integers(1, samples - 2), min_size=k, max_size=k,
                                   unique=True), "grid points")
        t_v = sorted(t_s * m / (samples - 1) for m in steps)  # each a_v_j as far from its pole
        a_v = [a - pole_bound(t0) + pole_bound(t) for a, t0, t in zip(case["a_v"], case["t_v"], t_v,
                                                                       strict=True)]
        case = dict(case, t_v=t_v, a_v=[float(a) for a in a_v])
    row = {c: np.nan for c in INPUTS} | {c: case[c] for c in ("q0", "final", "t_s", "n", "a")}
    row |= {component(key, j): case[key][j] for key in ("via", "t_v", "n_v", "a_v")
            for j in range(k)}
    row |= dict(case_id="c", label="", method="closed-form", tol=1e-12, max_iter=100,
                s_v0=np.nan, samples=samples)
    rows, recs = case_profiles(pd.DataFrame([row]), {})
    assume(rows["status"].iloc[0] == "exact")  # inside the numerical domain
    t, Y = recs[0].profiles["homotopy"]
    ns, at = _ns(t), _ns(case["t_v"])
    assert np.all(np.diff(t) >= 0)
    values, counts = np.unique(ns, return_counts=True)
    assert set(values[counts > 1]) <= set(at) and (counts[np.isin(values, at)] == 2).all()
    grid = _ns(np.linspace(0.0, 1.0, samples) * t_s)  # the uniform samples, those at a t_j dropped
    assert len(t) == np.isin(grid, at, invert=True).sum() + 2 * k
    s = pipeline.solve(**case)
    for t_j, ns_j in zip(case["t_v"], at, strict=True):
        (left, right) = np.flatnonzero(ns == ns_j)
        assert t[left] == t[right] == t_j
        for d in range(4):
            want = [s.evaluate(t_j, d, side=side) for side in ("left", "right")]
            np.testing.assert_allclose(Y[d, [left, right]], want, rtol=1e-12,
                                       atol=1e-12 * np.abs(Y[d]).max())
    np.testing.assert_array_equal(recs[0].waypoints[0], [0.0, *case["t_v"], t_s])
    np.testing.assert_array_equal(recs[0].waypoints[1], [case["q0"], *case["via"], case["final"]])


@pytest.mark.slow
def test_the_waypoints_are_points_at_0_every_t_j_and_t_s_in_float64(mv_run):
    rows, rec = mv_run["results"], mv_run["samples"]
    wp = rec[rec["method"] == "waypoints"]
    assert set(wp["quantity"]) == {"position"} and set(wp["case_id"]) == set(rows["case_id"])
    for r in rows.to_dict("records"):
        mine = wp[wp["case_id"] == r["case_id"]].sort_values("index")
        times = [0.0, *(r[f"t_v_{j}"] for j in range(K)), r["t_s"]]
        np.testing.assert_array_equal(mine["index"], _ns(times))
        np.testing.assert_array_equal(mine["value"], [r["q0"], *(r[f"via_{j}"] for j in range(K)),
                                                      r["final"]])
    names = []
    for f in mv_run["files"]:  # drawn as points (SeriesPoints), named per case, in /position
        for chunk in RrdReader(f).store().stream().filter(content="/position/waypoints/**",
                                                          is_static=True):
            batch = chunk.to_record_batch()
            assert "SeriesLines:names" not in batch.schema.names
            names += batch.column("SeriesPoints:names").to_pylist()[0]
    assert sorted(names) == sorted(f"waypoints {s}" for s in rows["series"])


@pytest.mark.slow
def test_each_fixed_point_case_has_a_trace_per_S_j_ending_at_its_results(mv_run):
    rows, rec = mv_run["results"], mv_run["samples"]
    fp = rows[rows["method"] == "fixed-point"]
    assert len(fp) == 3 and fp["status"].eq("converged").all()
    traces = rec[rec["timeline"] == "iteration"]
    assert set(traces["case_id"]) == set(fp["case_id"])
    for r in fp.to_dict("records"):
        for j in range(K):
            s = traces[(traces["case_id"] == r["case_id"]) & (traces["quantity"] == f"S_v[{j}]")]
            assert len(s) == r["iterations"] + 1
            assert s.sort_values("index")["value"].iloc[-1] == r[f"S_v_{j}"]  # bit for bit


@pytest.mark.slow
def test_the_info_of_a_case_gives_every_via_point_s_inputs_and_results(mv_run):
    rows = mv_run["results"]
    info = R.read_info(mv_run["files"])
    _, infos = R.read_batches(mv_run["files"], series=False)
    head = infos[0].head.splitlines()[2]
    for r in rows.to_dict("records"):
        line = info[r["case_id"]]
        for j in range(K):
            for c in ("via", "t_v", "n_v", "a_v", "S_v", "zeta_v", "r"):
                assert f"{c}_{j}={r[f'{c}_{j}']!r}" in line, (c, j)
                assert f" {c}_{j} |" in head
            assert f"continuity_{j}={r[f'continuity_{j}']}" in line
        # the one-via columns are NaN for k > 1: not shown
        assert not re.search(r"(^|, )(via|t_v|S_v|r)=", line.split(" | ", 2)[2]), line


def _darkness(fig, image: np.ndarray, points) -> list[int]:
    """At each ``(t, q)`` of the figure's position panel, the darkest pixel's brightest channel
    in the 3 x 3 pixels around it, in ``image``: the figure saved by the report (:func:`png`,
    a tight bounding box)."""
    renderer = fig.canvas.get_renderer()
    bbox = fig.get_tightbbox(renderer).padded(matplotlib.rcParams["savefig.pad_inches"])
    size = np.array([bbox.height, bbox.width]) * fig.dpi
    assert np.abs(np.array(image.shape[:2]) - size).max() < 1  # the report's layout
    out = []
    for t, q in points:
        x, y = fig.axes[0].transData.transform((t, q))
        col, row = round(x - bbox.x0 * fig.dpi), round(bbox.y1 * fig.dpi - y)
        out.append(int(image[row - 1:row + 2, col - 1:col + 2].max(axis=2).min()))
    return out


@pytest.mark.slow
def test_the_report_shows_every_rate_and_marks_every_waypoint_with_the_parquet_numbers(mv_run):
    rows = mv_run["results"]
    page = rendered(mv_run["html"])
    assert not page["console"], page["console"]
    ids = {f["id"] for f in page["figures"] if f["w"] > 0}
    assert {"fig-convergence-traces", "fig-iterations-vs-r", "fig-sweep-metrics"} <= ids
    # the convergence table: every r_j, the largest, predicted and observed counts
    table = next(t for t in page["tables"] if t["caption"].startswith("Fixed-point cases: the rate"))
    assert table["head"] == ["case", "case_id", "status", *(f"r_{j}" for j in range(K)), "r_max",
                             "predicted_iterations", "iterations"]
    by_id = rows.set_index("case_id")
    assert sorted(row[1] for row in table["rows"]) == sorted(rows.loc[rows["method"] == "fixed-point",
                                                                      "case_id"])
    for row in table["rows"]:
        cell, r = dict(zip(table["head"], row, strict=True)), by_id.loc[row[1]]
        rates = [r[f"r_{j}"] for j in range(K)]
        for j in range(K):
            assert number(cell[f"r_{j}"]) == pytest.approx(rates[j], rel=5e-6)
        assert number(cell["r_max"]) == pytest.approx(max(rates), rel=5e-6)
        assert int(cell["predicted_iterations"]) == r["predicted_iterations"]
        assert int(cell["iterations"]) == r["iterations"] and cell["status"] == r["status"]
    # the cases table: the class at every t_j
    cases = next(t for t in page["tables"] if t["caption"].startswith("Cases: inputs that vary"))
    for row in cases["rows"]:
        cell = dict(zip(cases["head"], row, strict=True))
        assert [cell[f"continuity_{j}"] for j in range(K)] == [
            by_id.loc[cell["case_id"], f"continuity_{j}"] for j in range(K)]
    # the per-case figures: one per closed-form case, every waypoint a black dot in the PNG
    run = load_run(mv_run["dir"])
    html = mv_run["html"].read_text()
    images = dict(re.findall(r'<figure id="fig-([^"]+)"><img src="data:image/png;base64,([^"]+)"',
                             html))
    solved = run.df[run.df["method"] == "closed-form"]
    assert len([f for f in page["figures"] if f["alt"].startswith("profiles of ")]) == len(solved)
    with matplotlib.rc_context(STYLE):
        _, recs = case_profiles(solved[profile_inputs(solved)], profile_baselines(run))
        for n, (r, rec) in enumerate(zip(solved.to_dict("records"), recs, strict=True)):
            notes = _baseline_notes(r, run.baselines, rec.profiles)
            fig = _profiles_figure(case_title(r, r["series"]), rec.profiles, r, notes)
            png(fig)  # drawn as the report draws it
            shown = base64.b64decode(images[f"case-{n + 1}-profiles"])
            image = np.asarray(Image.open(io.BytesIO(shown)).convert("RGB")).astype(int)
            times = [0.0, *(r[f"t_v_{j}"] for j in range(K)), r["t_s"]]
            places = [r["q0"], *(r[f"via_{j}"] for j in range(K)), r["final"]]
            dark = _darkness(fig, image, zip(times, places, strict=True))
            assert max(dark) < 60, dark  # black dots (the curves are blue, orange, green)
            # an empty place of the panel (early, high) is light: the check can fail
            (empty,) = _darkness(fig, image, [(0.05 * r["t_s"], max(places))])
            assert empty > 150


@pytest.mark.slow
def test_a_grid_over_two_via_entries_gets_heat_maps_of_their_columns(tmp_path):
    study = STUDY.replace('name = "mv-report"', 'name = "mv-grid"').replace(
        "t_v = [0.8, 1.6, 2.4]", "t_v = [0.8, { start = 1.4, stop = 1.8, num = 3 }, 2.4]").replace(
        'method = ["closed-form", "fixed-point"]', 'method = "closed-form"')
    study = study[:study.index("[baselines]")]
    (tmp_path / "mv-grid.toml").write_text(study)
    run = run_cli("run", tmp_path / "mv-grid.toml", "--data", tmp_path / "run", "--workers", "1")
    assert run.returncode == 0, run.stderr
    report = run_cli("report", "mv-grid", "--data", tmp_path / "run", "--out", tmp_path / "rep")
    assert report.returncode == 0, report.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "![sweep-heatmaps](figures/sweep-heatmaps.png)" in md
    assert re.search(r"Heat maps over `(t_v_1` × `a_v_1|a_v_1` × `t_v_1)`", md)
    assert "weakest continuity class of t_1 .. t_3 over" in md
    rows = pd.read_parquet(tmp_path / "run" / "results.parquet")
    best = md[md.index("**least overshoot"):].split("\n\n")[1].splitlines()[2:]
    assert len(best) == len(rows) == 9  # every case ranked, by the parquet's overshoot
    shown = [row.split(" | ")[0].strip("| ") for row in best]
    assert shown == rows.sort_values("overshoot", kind="stable")["case_id"].tolist()


DIVERGING = """\
name = "mv-diverging"
description = "k = 2: the last rate r_1 crosses 1 along the end term's shape"
[inputs]
q0 = 30.0
final = 120.0
t_s = 3.0
n = 50.0
a = { start = 2.0, stop = 2.46, num = 3 }
[via_points]
via = [100.0, 180.0]
t_v = [0.9, 1.8]
n_v = 2.0
a_v = 0.0
[solver]
method = "fixed-point"
[sampling]
samples = 51
"""


@pytest.mark.slow
def test_a_rate_above_1_diverges_and_the_report_names_that_rate(tmp_path):
    (tmp_path / "mv-diverging.toml").write_text(DIVERGING)
    run = run_cli("run", tmp_path / "mv-diverging.toml", "--data", tmp_path / "run")
    assert run.returncode == 0, run.stderr
    report = run_cli("report", "mv-diverging", "--data", tmp_path / "run", "--out", tmp_path / "rep")
    assert report.returncode == 0, report.stderr
    rows = pd.read_parquet(tmp_path / "run" / "results.parquet").set_index("case_id")
    assert rows["status"].tolist() == ["converged", "converged", "diverged"]
    assert (rows["r_1"] >= 1).tolist() == [False, False, True] and (rows["r_0"] < 1).all()
    md = (tmp_path / "rep" / "report.md").read_text()
    failures = md[md.index("**Cases that did not solve**"):].split("\n\n")[1].splitlines()
    head = [c.strip() for c in failures[0].strip("|").split("|")]
    assert head[:6] == ["case_id", "method", "status", "r_0", "r_1", "iterations"]
    (bad,) = [[c.strip() for c in line.strip("|").split("|")] for line in failures[2:]]
    r = rows.loc[bad[0]]
    assert r["status"] == bad[2] == "diverged"
    assert [float(bad[3]), float(bad[4])] == pytest.approx([r["r_0"], r["r_1"]], rel=5e-4)
    assert "a rate r_j >= 1, the iteration moves away" in md
    assert "![convergence-traces](figures/convergence-traces.png)" in md
