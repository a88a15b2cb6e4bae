"""Recordings of a real sweep: series named by the varied input, shades of the method's colour,
size per case, values round trip and `view --case` subsets (the legend in the real web viewer:
tests/e2e/test_viewer.py)."""

from __future__ import annotations

import colorsys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader

from pipeline import recording as R
from pipeline.core import model
from pipeline.recording.batches import float32_values
from pipeline.run.cases import solve_chunk
from pipeline.rundir import read_results
from pipeline.study import load_study
from tests.support import runs
from tests.support.runs import fig8_map, run_cli

N_CASES = runs.SWEEP_CASES


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    return runs.series_sweep(tmp_path_factory.mktemp("series"))


def _results(run: Path):
    """The results table, with each case's series name from the study's case table."""
    cases = load_study(run.parent / "series-sweep.toml").cases()[["case_id", "series"]]
    return read_results(run).drop(columns="series", errors="ignore").merge(cases, on="case_id")


def _files(run: Path) -> list[Path]:
    return sorted((run / "recordings").glob("chunk-*.rrd"))


def _static_series(files) -> list[tuple[str, list[str], list[int]]]:
    """(entity, names, rgba colours) of every homotopy position entity, read with Rerun's reader
    alone (the waypoints, ``/position/waypoints/**``, are points: read below)."""
    out = []
    for f in files:
        stream = RrdReader(f).store().stream().filter(content="/position/homotopy/**",
                                                      is_static=True)
        for chunk in stream:
            batch = chunk.to_record_batch()
            names = batch.column("SeriesLines:names").to_pylist()[0]
            colors = batch.column("SeriesLines:colors").to_pylist()[0]
            out.append((chunk.entity_path, names, colors))
    return out


def test_series_are_named_by_the_varied_input_and_the_id_stays_in_the_info(sweep):
    df = _results(sweep)
    entries = _static_series(_files(sweep))
    names = [n for _, ns, _ in entries for n in ns]
    assert len(entries) == 2  # one position entity per file: the 9 cases in 2 chunks
    assert sorted(names) == sorted(f"homotopy {s}" for s in df["series"])
    assert len(set(names)) == N_CASES
    n_values = {f"homotopy n={v:.4g}" for v in df["n"]}
    assert set(names) == n_values, names  # "homotopy n=3.172", not a case id
    batches, _ = R.read_batches(_files(sweep))
    info = R.read_info(_files(sweep))
    for row in df.itertuples():
        assert info[row.case_id].startswith(f"{row.series} | case {row.case_id} | ")
        assert f"n={row.n!r}" in info[row.case_id]
        (b,) = [b for b in batches if b.quantity == "position" and b.method == "homotopy"
                and row.case_id in b.case_ids]
        assert b.names[b.case_ids.index(row.case_id)] == f"homotopy {row.series}"


def test_every_case_records_its_three_waypoints_as_named_points(sweep):
    df = _results(sweep)
    rec = R.read_recording(_files(sweep))
    wp = rec[rec["method"] == "waypoints"]
    assert set(wp["quantity"]) == {"position"}
    for row in df.itertuples():
        mine = wp[wp["case_id"] == row.case_id].sort_values("index")
        np.testing.assert_array_equal(mine["index"], np.trunc(np.array([0.0, row.t_v, row.t_s]) * 1e9))
        np.testing.assert_array_equal(mine["value"], [row.q0, row.via, row.final])  # float64
    points = []
    for f in _files(sweep):
        stream = RrdReader(f).store().stream().filter(content="/position/waypoints/**",
                                                      is_static=True)
        points += [chunk.to_record_batch().column("SeriesPoints:names").to_pylist()[0]
                   for chunk in stream]
    assert sorted(n for ns in points for n in ns) == sorted(f"waypoints {s}" for s in df["series"])


def test_cases_of_a_method_get_distinct_shades_of_its_colour(sweep):
    base_hue = colorsys.rgb_to_hls(*(c / 255 for c in R.METHOD_COLORS["homotopy"]))[0]
    for _, _, rgba in _static_series(_files(sweep)):
        rgb = np.array([[(c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255] for c in rgba])
        hues = [colorsys.rgb_to_hls(*(c / 255))[0] for c in rgb]
        assert np.allclose(hues, base_hue, atol=0.01)  # one hue: a family of curves
        # neighbours in the sweep are far apart (golden-ratio steps), all pairs differ
        assert (np.abs(np.diff(rgb, axis=0)).max(axis=1) >= 20).all(), rgb
        assert len({tuple(c) for c in rgb}) == len(rgb)


def test_homotopy_values_round_trip_at_float32_precision(sweep):
    df = _results(sweep)
    rec = R.read_recording(_files(sweep))
    assert set(rec["case_id"]) == set(df["case_id"])
    assert set(rec["method"]) == {"homotopy", "waypoints"}
    rec = rec[rec["method"] == "homotopy"]
    for row in df.itertuples():
        t = np.sort(np.append(np.linspace(0.0, row.t_s, row.samples), row.t_v))
        want = model.via_point(t, row.q0, row.S_v, row.final, row.t_v, row.t_s, row.n, row.a,
                               row.n_v, row.a_v)
        for k, d in enumerate(R.DERIVATIVES):
            got = rec[(rec["case_id"] == row.case_id) & (rec["quantity"] == d)]
            assert np.abs(got["index"].to_numpy() - t * 1e9).max() <= 1.0
            np.testing.assert_allclose(got["value"].to_numpy(), want[k], rtol=2**-23,
                                       atol=1e-12 * np.abs(want[k]).max())


def test_view_case_writes_a_subset_with_the_same_names(sweep):
    df = _results(sweep)
    ids = df["case_id"].iloc[[1, 4, 8]].tolist()  # two from the first chunk, one from the second
    args = [x for c in ids for x in ("--case", c)]
    r = run_cli("view", "series-sweep", "--data", sweep, *args, "--print", env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    subset = Path(r.stdout.split()[-1])
    R.verify(subset)
    assert len(RrdReader(subset).blueprints()) == 1
    rec = R.read_recording(subset)
    assert set(rec["case_id"]) == set(ids)
    full = R.read_recording(_files(sweep))
    for c in ids:
        a = rec[rec["case_id"] == c].drop(columns="entity").reset_index(drop=True)
        b = full[full["case_id"] == c].drop(columns="entity").reset_index(drop=True)
        assert a.equals(b)
    names = {n for _, ns, _ in _static_series([subset]) for n in ns}
    assert names == {f"homotopy {s}" for s in df.set_index("case_id").loc[ids, "series"]}
    assert set(R.read_info(subset)) == set(ids)


def test_a_sweep_recording_is_below_10_kib_a_case(tmp_path):
    """The issue's figure: homotopy only, 201 samples, 4 derivatives; one chunk of 200 cases
    of a shape sweep solved and written by the real chunk solver (blueprint included)."""
    study = tmp_path / "size.toml"
    study.write_text(fig8_map("size", 20, 10, baselines=(), samples=201))
    cases = load_study(study).cases()
    path = tmp_path / "chunk.rrd"
    rows = solve_chunk(cases, {}, (str(path), "rid"))
    assert rows["status"].eq("exact").all() and len(rows) == 200
    per_case = path.stat().st_size / len(rows)
    assert per_case < 10 * 1024, f"{per_case / 1024:.2f} KiB a case"
    assert len(R.read_recording(path)) == 200 * (4 * 202 + 3)  # every sample and waypoint


@settings(max_examples=20, deadline=None)
@given(exponent=st.integers(-300, 300), seed=st.integers(0, 2**32 - 1))
def test_profiles_round_trip_as_their_float32_rounding(tmp_path_factory, exponent, seed):
    """Any magnitude: values inside float32's range read back as their float32 rounding
    exactly; finite values beyond it (which would round to inf) keep their float64 value."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-3, 1e-2, 60))
    y = rng.normal(size=(4, 60)) * 10.0**exponent
    y[1, 3] = np.inf
    cases = [R.CaseRecording(f"c{k}", {"n": float(k)}, {"homotopy": (t, y * (k + 1))})
             for k in range(3)]
    path = R.write_chunk_recording(tmp_path_factory.mktemp("f32") / "c.rrd", "rid", cases,
                                   blueprint=False)
    rec = R.read_recording(path)
    for k, case in enumerate(cases):
        for d, name in enumerate(R.DERIVATIVES):
            got = rec[(rec["case_id"] == case.case_id) & (rec["quantity"] == name)]["value"]
            want = np.where(np.isfinite(y[d]), float32_values(y[d] * (k + 1)), np.nan)
            np.testing.assert_array_equal(got.to_numpy(), want)
