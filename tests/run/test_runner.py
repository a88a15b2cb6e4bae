"""The pipeline end to end: study -> parallel runner -> parquet shards, Rerun recordings."""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pipeline
from pipeline import recording as R
from pipeline.cli import main
from pipeline.core import model
from pipeline.run.cases import FAULT_ENV, solve_chunk
from pipeline.run.executors import NO_WORKERS_TIMEOUT
from pipeline.run.runner import read_results
from pipeline.study import load_study
from tests.support import browser, runs
from tests.support.runs import EXAMPLE, ROOT, fig8_map, run_cli

VOLATILE = ["solve_time", "toppra_path_solve_time", "toppra_waypoints_solve_time",
            "ruckig_solve_time"]



def stable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=[c for c in VOLATILE if c in df]).reset_index(drop=True)


@pytest.fixture(scope="module")
def example_run(tmp_path_factory):
    return runs.example_run(tmp_path_factory.mktemp("runs") / "example")


def test_results_match_the_library_case_by_case(example_run):
    df = read_results(example_run)
    assert len(df) == 12 and df["case_id"].is_unique
    for row in df.itertuples():
        s = pipeline.solve(row.q0, row.via, row.final, row.t_v, row.t_s, row.n, row.a, row.n_v,
                           row.a_v, method=row.method, tol=row.tol, max_iter=row.max_iter)
        assert row.status == s.status
        assert row.iterations == s.iterations
        np.testing.assert_allclose([row.S_v, row.zeta, row.zeta_v, row.r],
                                   [s.S_v, s.zeta, s.zeta_v, s.r], rtol=1e-13)
    manifest = json.loads((example_run / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    assert manifest["counts"] == df["status"].value_counts().to_dict()
    assert manifest["study_text"] == EXAMPLE.read_text()
    assert {"numpy", "rerun-sdk", "toppra"} <= set(manifest["versions"])


def test_recordings_hold_every_case_and_trace_with_the_model_values(example_run):
    files = sorted((example_run / "recordings").glob("*.rrd"))
    assert files
    R.verify(files)
    assert len(R.recording_ids(files)) == 1  # one recording across the chunk files
    rec = R.read_recording(files)
    df = read_results(example_run)
    for row in df.itertuples():
        for derivative in ("position", "velocity", "acceleration", "jerk"):
            mine = (rec["case_id"] == row.case_id) & (rec["quantity"] == derivative)
            got = rec[mine & (rec["method"] == "homotopy")].sort_values("index", kind="stable")
            assert len(got) == row.samples + 1
            # the runner samples samples points on [0, t_s] plus t_v; times are stored in ns
            t = np.sort(np.append(np.linspace(0.0, row.t_s, row.samples), row.t_v))
            assert np.abs(got["index"].to_numpy() - t * 1e9).max() <= 1.0  # Rerun truncates to ns
            k = ("position", "velocity", "acceleration", "jerk").index(derivative)
            want = model.via_point(t, row.q0, row.S_v, row.final, row.t_v, row.t_s, row.n, row.a,
                                   row.n_v, row.a_v)[k]
            # profiles are recorded rounded to float32 (the parquet keeps float64)
            np.testing.assert_allclose(got["value"].to_numpy(), want, rtol=2.0**-23,
                                       atol=1e-12 * np.abs(want).max())
            assert (mine & (rec["method"] == "williams")).any()
        trace = rec[(rec["case_id"] == row.case_id) & (rec["quantity"] == "S_v")]
        if row.method == "fixed-point":
            assert len(trace) == row.iterations + 1
            assert trace.sort_values("index")["value"].iloc[-1] == pytest.approx(row.S_v, rel=1e-12)
        else:
            assert trace.empty
    info = R.read_info(files)
    assert set(info) == set(df["case_id"])
    from rerun.chunk import RrdReader

    # the viewer's layout is in every file (whichever the viewer loads first)
    assert [len(RrdReader(f).blueprints()) for f in files] == [1] * len(files)


def test_no_stream_in_the_parent_and_rerun_cli_verifies(example_run):
    files = sorted((example_run / "recordings").glob("*.rrd"))
    r = subprocess.run([R.rerun_cli(), "rrd", "verify", *map(str, files)], capture_output=True,
                       text=True, env={**os.environ, "CI": "1"})
    assert r.returncode == 0, r.stderr


def test_rerun_refuses_an_existing_run_without_resume(example_run):
    r = run_cli("run", EXAMPLE, "--data", example_run)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--resume" in r.stderr


def _sweep(tmp_path, num_n=6) -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(fig8_map("sweep", num_n, 8, methods=("closed-form", "fixed-point")))
    return p


def _limits_cases(tmp_path):
    cases = load_study(ROOT / "studies" / "limits.toml").cases().iloc[:8].reset_index(drop=True)
    cases.loc[3, ["v_max", "a_max"]] = 1e-9, 1e-12  # baselines take ~1e11 s
    return cases, "limits", {"williams": True, "ruckig": True}


def _huge_time_cases(tmp_path):
    study = tmp_path / "huge.toml"
    study.write_text(fig8_map("huge", 1, 8))  # 8 closed-form cases
    cases = load_study(study).cases()
    cases.loc[3, "t_s"] = 1e300  # refused by the domain check or by the recorder
    return cases, "cases", {"williams": True}


@pytest.mark.parametrize("make", [_limits_cases, _huge_time_cases])
def test_a_case_that_cannot_be_recorded_is_an_error_row_and_its_chunk_is_recorded(tmp_path, make):
    """Rerun holds times up to ~9.2e9 s (int64 ns): one case beyond it made the whole chunk's
    recording fail, and all its cases ``failed``.  Directly through solve_chunk: whatever
    reaches the recorder, not only what a study file lets through."""
    cases, kind, baselines = make(tmp_path)
    bad = cases["case_id"].iloc[3]
    path = tmp_path / "chunk.rrd"
    rows = solve_chunk(cases, baselines, (str(path), "rid"), kind)
    plain = solve_chunk(cases, baselines, None, kind)
    assert rows.loc[3, "status"] == "error"
    if plain.loc[3, "status"] != "error":
        assert rows.loc[3, "message"].startswith("not recorded: ")
        assert "9.2e+09 s" in rows.loc[3, "message"]
        assert rows.loc[3, "S_v"] == plain.loc[3, "S_v"]  # what was computed is kept
    others = rows.drop(index=3)
    assert others["status"].isin(["exact", "converged"]).all()
    pd.testing.assert_frame_equal(stable(others), stable(plain.drop(index=3)))
    R.verify(path)
    assert set(R.read_info([path])) == set(others["case_id"])
    assert bad not in set(R.read_recording([path])["case_id"])


@pytest.mark.slow
def test_kill_9_then_resume_equals_an_uninterrupted_run(tmp_path):
    study = _sweep(tmp_path, num_n=12)  # 192 cases, 24 chunks of 8
    full = tmp_path / "full"
    assert run_cli("run", study, "--data", full, "--workers", 2).returncode == 0
    part = tmp_path / "part"
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "run", str(study), "--data",
                             str(part), "--workers", "2"], cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    shards = part / "results.parquet"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(shards.glob("chunk-*.parquet"))) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the runner and its workers, mid-run
    proc.wait(30)
    n_done = len(list(shards.glob("chunk-*.parquet")))
    assert 3 <= n_done < 24, "the run finished before it could be killed"
    partial = pd.read_parquet(shards)  # only complete shards are visible
    assert len(partial) == 8 * len(list(shards.glob("chunk-*.parquet")))
    r = run_cli("run", study, "--data", part, "--resume", "--workers", 1)
    assert r.returncode == 0, r.stderr
    assert "already complete" in r.stderr
    pd.testing.assert_frame_equal(stable(read_results(part)), stable(read_results(full)))
    R.verify(sorted((part / "recordings").glob("chunk-*.rrd")))


def test_a_resumed_run_keeps_the_chunks_its_manifest_states(tmp_path, monkeypatch):
    """A run started under another chunking rule (an older version's) resumes in its own
    chunks: the shard it misses is redone for exactly its cases, none twice."""
    from pipeline.run import runner

    study = load_study(_sweep(tmp_path, num_n=2))  # 32 cases
    out = tmp_path / "run"
    monkeypatch.setattr(runner, "chunk_size_for", lambda n, cheap=False: 5)
    runner.run_study(study, out, workers=1, recordings=False, progress_stream=io.StringIO())
    monkeypatch.undo()
    assert runner.chunk_size_for(study.size) != 5  # today's rule chunks otherwise
    full = read_results(out)
    (out / "results.parquet" / "chunk-00002.parquet").unlink()
    progress = io.StringIO()
    runner.run_study(study, out, workers=1, resume=True, recordings=False, progress_stream=progress)
    assert "7 chunks of 5, 6 chunks already complete" in progress.getvalue()
    again = read_results(out)
    assert again["case_id"].is_unique and len(again) == study.size
    pd.testing.assert_frame_equal(stable(again), stable(full))
    assert json.loads((out / "manifest.json").read_text())["chunk_size"] == 5


@pytest.mark.slow
def test_a_case_that_kills_its_worker_is_retried_then_failed(tmp_path):
    study = _sweep(tmp_path, num_n=4)  # 64 cases
    victim = load_study(study).cases()["case_id"].iloc[21]
    out = tmp_path / "out"
    r = run_cli("run", study, "--data", out, "--workers", 2, env={FAULT_ENV: victim})
    assert r.returncode == 0, r.stderr
    df = read_results(out)
    assert len(df) == 64 and df["case_id"].is_unique
    bad = df[df["case_id"] == victim]
    assert bad["status"].tolist() == ["failed"]
    assert "worker died" in bad["message"].iloc[0]
    clean = tmp_path / "clean"
    assert run_cli("run", study, "--data", clean, "--workers", 2).returncode == 0
    want = read_results(clean)
    keep = df["case_id"] != victim
    pd.testing.assert_frame_equal(stable(df[keep]), stable(want[want["case_id"] != victim]),
                                  check_index_type=False)


@pytest.mark.slow
def test_dask_bisects_a_killer_case_and_never_hangs(tmp_path):
    """An injected case that kills every worker it runs on, on a real LocalCluster, several
    times: the run ends (it hung once in four tries on an empty cluster: dask's nanny does
    not restart a worker killed during its own start-up), the right case is ``failed``, every
    other row is the process backend's, and dask's own logs stay off the terminal."""
    study = _sweep(tmp_path, num_n=4)  # 64 cases, 8 chunks
    victim = load_study(study).cases()["case_id"].iloc[21]
    clean = tmp_path / "clean"
    assert run_cli("run", study, "--data", clean, "--workers", 2).returncode == 0
    want = read_results(clean)
    want = want[want["case_id"] != victim]
    for k in range(2):
        out = tmp_path / f"dask{k}"
        t0 = time.monotonic()
        r = run_cli("run", study, "--data", out, "--workers", 2, "--backend", "dask",
                    env={FAULT_ENV: victim, "CI": "1"}, timeout=240)
        assert r.returncode == 0, r.stderr
        assert time.monotonic() - t0 < 180
        assert "Traceback" not in r.stderr and "distributed." not in r.stderr, r.stderr
        df = read_results(out)
        assert len(df) == 64 and df["case_id"].is_unique
        bad = df[df["status"] == "failed"]
        assert bad["case_id"].tolist() == [victim] and "worker died" in bad["message"].iloc[0]
        pd.testing.assert_frame_equal(stable(df[df["case_id"] != victim]), stable(want),
                                      check_index_type=False)
        files = sorted((out / "recordings").glob("*.rrd"))  # pieces' files from the bisection
        R.verify(files)
        assert set(R.read_info(files)) == set(want["case_id"])


@pytest.mark.slow
def test_dask_without_workers_ends_the_run_in_one_line(tmp_path):
    """A scheduler that never gets a worker: the run ends (exit 1, one line) instead of
    waiting forever."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                                  "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        browser.wait_for_port(port, scheduler, 60)  # the scheduler listens
        t0 = time.monotonic()
        r = run_cli("run", EXAMPLE, "--data", tmp_path / "out", "--backend", "dask", "--scheduler",
                    f"tcp://127.0.0.1:{port}", env={"CI": "1", "PIPELINE_NO_WORKERS_TIMEOUT": "5"},
                    timeout=NO_WORKERS_TIMEOUT + 120)
        assert time.monotonic() - t0 < 5 + 60
    finally:
        scheduler.terminate()
        scheduler.wait(30)
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert "has had no worker for 5 s" in lines[-1] and "--resume" in lines[-1], r.stderr
    assert "Traceback" not in r.stderr
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["status"].startswith("failed")


@pytest.mark.slow
def test_edge_cases_print_no_warnings(tmp_path):
    """The convergence study (a up to 2.46, the pole bound is 2.4641; the fixed point diverges
    past r = 1) and a limits study whose baselines need 1e11 s: stderr holds the run's own lines,
    no numpy/scipy/Rerun warning with its source excerpt."""
    limits = tmp_path / "limits.toml"
    limits.write_text((ROOT / "studies" / "limits.toml").read_text()
                      .replace("v_max = 200.0", "v_max = [1e-9, 200.0]")
                      .replace("[sampling]\nsamples = 301", "[sampling]\nsamples = 51"))
    for study in (ROOT / "studies" / "convergence.toml", limits):
        r = run_cli("run", study, "--data", tmp_path / study.stem, "--workers", 2, env={"CI": "1"})
        assert r.returncode == 0, r.stderr
        lines = r.stderr.strip().splitlines()
        assert lines[0].startswith(f"{study.stem.split('.')[0]}: ") and " cases in " in lines[0]
        noise = [x for x in lines[1:] if not re.fullmatch(r"\d+/\d+ cases, .* failures", x)]
        assert not noise, r.stderr


@pytest.mark.slow
def test_dask_backend_gives_the_same_table(example_run, tmp_path):
    out = tmp_path / "dask"
    r = run_cli("run", EXAMPLE, "--data", out, "--backend", "dask", "--workers", 2)
    assert r.returncode == 0, r.stderr
    pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(example_run)))
    R.verify(sorted((out / "recordings").glob("*.rrd")))


def test_dry_run_prints_size_and_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(EXAMPLE), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "12 cases" in out
    assert not (tmp_path / "data").exists()


VALID = textwrap.dedent("""\
    name = "v"
    [inputs]
    q0 = 0.0
    via = 10.0
    final = 20.0
    t_v = 1.0
    t_s = 2.0
    n = 3.0
    a = 0.5
    n_v = 3.0
    a_v = 0.2
    """)

MUTATIONS = [
    ("a = 0.5", "a = 2.0"),              # above the pole bound
    ("n = 3.0", "n = 1.0"),              # n <= 1
    ("n = 3.0", "nn = 3.0"),             # unknown key (and n missing)
    ("t_v = 1.0", "t_v = 2.5"),          # t_v >= t_s
    ("q0 = 0.0", "q0 = nan"),            # NaN
    ("q0 = 0.0", "q0 = []"),             # empty axis
    ("q0 = 0.0", 'q0 = "zero"'),         # wrong type
    ('name = "v"', 'name = "V V"'),      # bad name
    ("a_v = 0.2", "a_v = 'c3'"),         # unknown rule
    ("t_s = 2.0", "t_s = { start = 1 }"),  # bad range table
    ("[inputs]", "[inputz]"),            # unknown table
    ("n = 3.0", "n = [3.0,"),            # TOML syntax error
]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.sampled_from(MUTATIONS), min_size=1, max_size=3, unique=True))
def test_malformed_studies_give_one_line_errors_exit_2_and_write_nothing(
        tmp_path_factory, mutations):
    tmp = tmp_path_factory.mktemp("bad")
    text = VALID
    for old, new in mutations:
        text = text.replace(old, new, 1)
    path = tmp / "study.toml"
    path.write_text(text)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(path), "--data", str(tmp / "out")])
    assert code == 2, (text, err.getvalue())
    lines = err.getvalue().strip().splitlines()
    assert lines and all(line.startswith("study.toml: ") for line in lines), err.getvalue()
    assert not (tmp / "out").exists()


def test_malformed_study_through_the_real_cli(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(VALID.replace("a = 0.5", "a = 2.0").replace("n_v = 3.0", "n_v = 0.5"))
    r = run_cli("run", path, "--data", tmp_path / "out")
    assert r.returncode == 2
    assert r.stderr.splitlines() == [
        "study.toml: inputs.a: a = 2.0 is outside the domain: a < 1.82843 (the pole bound for "
        "t_s = 2) (case 1 of 1)",
        "study.toml: inputs.n_v: n_v = 0.5 is outside the domain: n_v > 1 (case 1 of 1)",
    ]
    assert not (tmp_path / "out").exists()


def test_view_writes_a_subset_by_query_or_case_id(example_run):
    df = read_results(example_run)
    best = df.sort_values("overshoot")["case_id"].head(3).tolist()
    r = run_cli("view", "example", "--data", example_run, "--best", "overshoot", "--limit", 3,
                "--print")
    assert r.returncode == 0, r.stderr
    subset = Path(r.stdout.split()[-1])
    assert subset.exists() and subset.parent.name == "views"
    rec = R.read_recording([subset])
    cases_in = set(rec["case_id"])
    assert cases_in == set(best)
    r = run_cli("view", "example", "--data", example_run, "--case", df["case_id"].iloc[0], "--print")
    assert r.returncode == 0 and R.read_info([Path(r.stdout.split()[-1])]).keys() == {
        df["case_id"].iloc[0]}
    bad = run_cli("view", "example", "--data", example_run, "--best", "nope", "--print")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1


def test_a_c1_case_whose_jerk_cost_is_unbounded_stays_solved(tmp_path):
    """A jump of the acceleration at t_v makes ``jerk_cost`` inf: a fact of the trajectory, not
    a metric that failed (a solved row with a non-finite metric is ``inaccurate``)."""
    study = tmp_path / "c1.toml"
    study.write_text(fig8_map("c1", 2, 2))  # Figure 8's family, a_v by the C1 rule
    rows = solve_chunk(load_study(study).cases(), {}, None, "cases")
    assert rows["status"].isin(["exact", "converged"]).all(), rows["message"].tolist()
    assert (rows["continuity"] == "C1").all() and (rows["jerk_cost"] == np.inf).all()


#: Two design problems with a front each (pymoo) and toppra's retiming (a baseline): what a
#: case imports on first use.
_FRONT_AND_TOPPRA = """name = "preload"
description = "two fronts and toppra's retiming, one chunk each"
[zip.figure]
q0 = [30.0, 10.0]
via = [180.0, 25.0]
final = [120.0, 62.0]
[inputs]
t_v = 1.5
t_s = 3.0
[design]
continuity = "C1"
pareto = ["overshoot", "j_peak"]
front_size = 8
generations = 2
[baselines]
toppra_path = true
"""


@pytest.mark.slow
def test_a_pools_workers_inherit_toppra_and_pymoo_from_the_run(tmp_path):
    """toppra (with matplotlib) and pymoo are imported once, in the run, before its pool forks
    the workers: Python's own import log (PYTHONPROFILEIMPORTTIME, which every process of
    the run writes to the run's stderr) names each once, though both workers solved a case."""
    study = tmp_path / "preload.toml"
    study.write_text(_FRONT_AND_TOPPRA)
    r = run_cli("run", study, "--data", tmp_path / "out", "--workers", 2, "--no-recordings",
                env={"PYTHONPROFILEIMPORTTIME": "1"})
    assert r.returncode == 0, r.stderr[-3000:]
    imported = [line.rsplit("|", 1)[1].strip() for line in r.stderr.splitlines()
                if line.startswith("import time:")]
    for module in ("toppra", "matplotlib.pyplot", "pymoo.algorithms.moo.nsga2"):
        assert imported.count(module) == 1, (module, imported.count(module))
    assert set(read_results(tmp_path / "out")["status"]) <= {"exact", "converged"}
