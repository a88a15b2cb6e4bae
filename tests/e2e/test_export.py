"""`python -m pipeline export` on real runs (a 1-DOF study, a Panda study): every format's
samples equal the trajectories solved again here at those times, the JointTrajectory layout,
units and metadata, each bad request one line; the run directory's one option name; and no
`rerun` process outlives `view --web` after SIGTERM or SIGINT."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import pipeline
from pipeline import solve
from pipeline.cli import main
from pipeline.core.domain import INPUTS
from tests.core.test_sampling import _check_joint_trajectory
from tests.robot.test_dynamics import STUDY as PANDA_STUDY
from tests.support.runs import FIG8_WAYPOINTS, ROOT, fig8_map, run_cli

RTOL = 1e-12


def _relative(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.fixture(scope="module")
def one_dof(tmp_path_factory):
    """A 2 x 1 shape map around Figure 8 with Williams and ruckig, recordings on."""
    tmp = tmp_path_factory.mktemp("export-1dof")
    (tmp / "exp.toml").write_text(fig8_map("exp", 2, 1, baselines=("williams", "ruckig")))
    r = run_cli("run", tmp / "exp.toml", "--data", tmp / "run", "--workers", "1", env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    return tmp / "run", pd.read_parquet(tmp / "run" / "results.parquet")


@pytest.fixture(scope="module")
def panda(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export-panda")
    (tmp / "dyn-panda.toml").write_text(PANDA_STUDY)
    r = run_cli("run", tmp / "dyn-panda.toml", "--data", tmp / "run", "--no-recordings")
    assert r.returncode == 0, r.stderr
    return tmp / "run", pd.read_parquet(tmp / "run" / "results.parquet")


def _export(run_dir, out, *args, name="exp"):
    r = run_cli("export", name, "--data", run_dir, "--out", out, *map(str, args), timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith(f"-> {out}")
    return out


def _solution(row) -> object:
    """The row's case solved again by the library's one-case solver (another path than the
    run's batch solver)."""
    return solve(*(float(row[k]) for k in INPUTS), time_unit=float(row.get("time_unit", 1.0)))


def _read_csv(path: Path):
    meta = {}
    for line in path.read_text().splitlines():
        if not line.startswith("# "):
            break
        key, _, value = line[2:].partition(": ")
        meta[key] = json.loads(value)
    return meta, pd.read_csv(path, comment="#", dtype={"case_id": str})


# ---------------------------------------------------------------------------- 1-DOF


def test_a_csv_export_is_the_solution_at_k_over_rate_in_degrees(one_dof, tmp_path):
    run_dir, df = one_dof
    row = df.iloc[1]
    meta, samples = _read_csv(_export(run_dir, tmp_path / "a.csv", "--case", row["case_id"],
                                      "--rate", 1000, "--format", "csv"))
    assert meta["study"] == "exp" and meta["version"] == pipeline.__version__
    assert meta["method"] == "homotopy" and meta["rate_hz"] == 1000.0
    assert meta["units"]["q"] == "deg" and meta["units"]["t"] == "s"
    assert meta["cases"] == [row["case_id"]] and meta["joint_names"] == ["joint"]
    assert list(samples.columns) == ["case_id", "t", "q", "v", "a", "j"]
    t = samples["t"].to_numpy()
    assert t[-1] == row["t_s"] and np.array_equal(t[:-1], np.arange(t.size - 1) / 1000)
    s = _solution(row)
    for k, col in enumerate("qvaj"):
        assert _relative(samples[col], s.evaluate(t, k, side="right")) <= RTOL, col


def test_npz_and_json_hold_the_csv_s_samples_and_metadata(one_dof, tmp_path):
    run_dir, df = one_dof
    ids = df["case_id"].tolist()
    common = ["--query", "status == 'exact'", "--rate", 200]
    _, csv = _read_csv(_export(run_dir, tmp_path / "a.csv", *common, "--format", "csv"))
    npz = np.load(_export(run_dir, tmp_path / "a.npz", *common, "--format", "npz"))
    doc = json.loads(_export(run_dir, tmp_path / "a.json", *common, "--format", "json").read_text())
    assert npz["case_ids"].tolist() == ids == json.loads(str(npz["metadata"]))["cases"]
    assert [c["case_id"] for c in doc["cases"]] == ids and doc["metadata"]["units"]["q"] == "deg"
    for i, case in enumerate(ids):
        mine = csv[csv["case_id"] == case]
        assert np.array_equal(npz[f"{case}/t"], mine["t"].to_numpy())  # the same numbers written
        assert np.array_equal(doc["cases"][i]["samples"]["t"], mine["t"].to_numpy())
        for col in "qvaj":
            assert np.array_equal(npz[f"{case}/{col}"][:, 0], mine[col].to_numpy())
            assert np.array_equal(doc["cases"][i]["samples"][col], mine[col].to_numpy())


def test_a_joint_trajectory_export_is_ros_s_message_in_radians(one_dof, tmp_path):
    run_dir, df = one_dof
    doc = json.loads(_export(run_dir, tmp_path / "a.json", "--best", "j_peak", "--rate", 500,
                             "--format", "joint_trajectory").read_text())
    best = df.sort_values("j_peak").iloc[0]
    assert doc["metadata"]["units"]["q"] == "rad" and doc["metadata"]["cases"] == [best["case_id"]]
    (entry,) = doc["trajectories"]
    assert entry["case_id"] == best["case_id"]
    msg = entry["joint_trajectory"]
    _check_joint_trajectory(msg, 1)
    s = _solution(best)
    t = np.append(np.arange(len(msg["points"]) - 1) / 500, s.t_s)
    for k, key in enumerate(("positions", "velocities", "accelerations")):
        got = np.array([p[key][0] for p in msg["points"]])
        assert _relative(got, np.radians(s.evaluate(t, k, side="right"))) <= RTOL, key


@pytest.mark.parametrize("method", ["williams", "ruckig"])
def test_a_baseline_exports_its_own_motion_from_q0_to_the_final_position(one_dof, tmp_path,
                                                                         method):
    run_dir, df = one_dof
    row = df.iloc[0]
    meta, samples = _read_csv(_export(run_dir, tmp_path / "b.csv", "--case", row["case_id"],
                                      "--rate", 2000, "--format", "csv", "--method", method))
    assert meta["method"] == method
    t = samples["t"].to_numpy()
    assert _relative(t[-1], row[f"{method}_duration"]) <= RTOL  # the run's duration again
    assert abs(samples["q"].iloc[0] - row["q0"]) <= 1e-9 * abs(row["q0"])
    assert abs(samples["q"].iloc[-1] - row["final"]) <= 1e-9 * abs(row["final"])
    # the sampled peak speed never exceeds the run's exact one, and comes within a sample of it
    v_peak = row[f"{method}_v_peak"]
    assert samples["v"].abs().max() <= v_peak * (1 + 1e-9)
    assert samples["v"].abs().max() >= v_peak * (1 - 1e-3)


def test_a_fixed_time_export_is_the_runs_motion_at_the_homotopys_end_state(tmp_path):
    """A least-peak motion takes the homotopy's end conditions (here v = 0 at t_s, the rule
    ``rest``): the export solves it again from the row's metrics as the run did, so it ends at
    rest and peaks at the run's bound."""
    study = tmp_path / "rest.toml"
    study.write_text('name = "rest"\n' + FIG8_WAYPOINTS + 'n = 2.0\na = "rest"\nn_v = "c2"\n'
                     'a_v = "c2"\n[sampling]\nsamples = 51\n[baselines]\nleast_jerk = true\n')
    run_dir = tmp_path / "run"
    assert run_cli("run", study, "--data", run_dir, "--no-recordings").returncode == 0
    row = pd.read_parquet(run_dir / "results.parquet").iloc[0]
    assert row["least_jerk_end_condition"] == "v"
    _, samples = _read_csv(_export(run_dir, tmp_path / "lj.csv", "--case", row["case_id"],
                                   "--rate", 2000, "--format", "csv", "--method", "least_jerk",
                                   name="rest"))
    assert abs(samples["v"].iloc[-1]) <= 1e-9 * row["least_jerk_v_peak"]
    assert _relative(samples["j"].abs().max(), row["least_jerk_j_peak"]) <= 1e-9


# ---------------------------------------------------------------------------- a Panda motion


def test_a_panda_motion_exports_every_joint_in_radians_by_its_joint_names(panda, tmp_path):
    run_dir, df = panda
    motion = df["problem_id"].iloc[0]
    doc = json.loads(_export(run_dir, tmp_path / "p.json", "--case", motion, "--rate", 1000,
                             "--format", "joint_trajectory", name="dyn-panda").read_text())
    names = [f"panda_joint{k}" for k in range(1, 8)]
    assert doc["metadata"]["joint_names"] == names and doc["metadata"]["units"]["q"] == "rad"
    msg = doc["trajectories"][0]["joint_trajectory"]
    _check_joint_trajectory(msg, 7)
    assert msg["joint_names"] == names
    t_s = float(df["t_s"].iloc[0])
    t = np.append(np.arange(len(msg["points"]) - 1) / 1000, t_s)
    for j, (_, row) in enumerate(df.sort_values("joint").iterrows()):
        s = _solution(row)
        for k, key in enumerate(("positions", "velocities", "accelerations")):
            got = np.array([p[key][j] for p in msg["points"]])
            assert _relative(got, s.evaluate(t, k, side="right")) <= RTOL, (names[j], key)


@pytest.mark.parametrize("method", ["toppra", "ruckig", "williams"])
def test_a_panda_motion_s_baselines_are_the_run_s_motions(panda, tmp_path, method):
    run_dir, df = panda
    motion = df["problem_id"].iloc[0]
    meta, samples = _read_csv(_export(run_dir, tmp_path / "m.csv", "--case", f"{motion}-j3",
                                      "--rate", 1000, "--format", "csv", "--method", method,
                                      name="dyn-panda"))
    assert meta["cases"] == [motion]  # a joint row stands for its motion
    duration = df["t_s"].iloc[0] if method == "williams" else df[f"robot_{method}_duration"].iloc[0]
    assert _relative(samples["t"].iloc[-1], duration) <= 1e-9
    joints = json.loads(df["joints"].iloc[0])
    q = samples[[f"q_panda_joint{k}" for k in range(1, 8)]].to_numpy()
    assert np.abs(q[0] - joints["q0"]).max() <= 1e-9 and np.abs(q[-1] - joints["final"]).max() <= 1e-9


def test_best_chooses_motions_not_joint_rows(panda, tmp_path):
    run_dir, df = panda
    meta, samples = _read_csv(_export(run_dir, tmp_path / "b.csv", "--best", "v_peak:max",
                                      "--limit", 3, "--rate", 100, "--format", "csv",
                                      name="dyn-panda"))
    assert meta["cases"] == [df["problem_id"].iloc[0]]  # 7 joint rows, one motion
    assert samples["case_id"].unique().tolist() == meta["cases"]


# ---------------------------------------------------------------------------- bad requests


def _one_line(r, code=2) -> str:
    assert r.returncode == code, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.mark.parametrize(("args", "says"), [
    (["--method", "nope"], "error: --method nope: no such method (one of homotopy, williams, ruckig)"),
    (["--method", "toppra_path"], "error: --method toppra_path: the study did not run it"),
    (["--method", "optimal_path"], "error: --method optimal_path: a duration only, no trajectory"),
    (["--rate", "0"], "error: --rate 0: samples a second, a finite number > 0"),
    (["--rate", "-1"], "error: --rate -1: samples a second"),
    (["--rate", "nan"], "error: --rate nan: samples a second"),
    (["--rate", "inf"], "error: --rate inf: samples a second"),
    (["--case", "0123456789abcdef"], "error: --case 0123456789abcdef: no such case"),
    (["--query", ""], "error: --query '': an empty query"),
    (["--query", "n > 1e9"], "error: --query 'n > 1e9': no case matches"),
    (["--query", "no_such == 1"], "error: --query 'no_such == 1':"),
    (["--best", "no_such"], "error: --best 'no_such': no such column"),
], ids=["unknown-method", "method-not-run", "duration-only", "rate-0", "rate-negative", "rate-nan",
        "rate-inf", "unknown-case", "empty-query", "no-match", "bad-query", "bad-column"])
def test_a_bad_export_request_is_one_line_and_writes_nothing(one_dof, tmp_path, args, says,
                                                             capsys):
    run_dir, df = one_dof
    given = dict(zip(args[::2], args[1::2], strict=True))
    choice = [] if {"--case", "--query", "--best"} & set(given) else ["--case", df["case_id"][0]]
    rest = {"--rate": "100", "--format": "csv", **given}
    code = main(["export", "exp", "--data", str(run_dir), "--out", str(tmp_path / "x.csv"),
                 *choice, *(x for kv in rest.items() for x in kv)])  # the CLI in this process
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(says), lines
    assert list(tmp_path.iterdir()) == []


def test_an_export_without_a_choice_of_cases_is_one_line(one_dof):
    r = run_cli("export", "exp", "--data", one_dof[0], "--rate", "100", "--format", "csv")
    assert _one_line(r) == ("error: export: choose the cases with --case ID, --query Q or "
                            "--best COLUMN")


def test_an_export_that_cannot_be_written_is_one_line_exit_1_and_no_file(one_dof, tmp_path):
    (tmp_path / "file").write_text("not a directory")
    out = tmp_path / "file" / "x.csv"
    r = run_cli("export", "exp", "--data", one_dof[0], "--out", out, "--case",
                one_dof[1]["case_id"][0], "--rate", "100", "--format", "csv")
    assert _one_line(r, code=1).startswith(f"error: cannot write {out}")


def test_an_export_replaces_its_file_whole_and_leaves_no_temporary(one_dof, tmp_path):
    out = tmp_path / "x.csv"
    out.write_text("old contents " * 10_000)
    _export(one_dof[0], out, "--case", one_dof[1]["case_id"][0], "--rate", 50, "--format", "csv")
    assert out.read_text().startswith("# study: ") and [p.name for p in tmp_path.iterdir()] == ["x.csv"]


# ---------------------------------------------------------------------------- one option name


def test_the_run_directory_is_data_in_every_command_and_out_names_outputs():
    for command in ("run", "report", "view", "export"):
        r = run_cli(command, "--help")
        assert "--data DIR" in r.stdout, command
    assert "--out" not in run_cli("run", "--help").stdout
    assert "--out" not in run_cli("view", "--help").stdout


def test_the_old_out_of_view_still_works_with_a_one_line_hint(one_dof):
    r = run_cli("view", "exp", "--out", one_dof[0], "--print")
    assert r.returncode == 0, r.stderr
    hints = [line for line in r.stderr.splitlines() if line.startswith("hint: ")]
    assert hints == ["hint: `view --out DIR` is now `view --data DIR` (the run directory in every "
                     "command); --out goes in the next release"]


def test_the_old_out_of_run_still_writes_the_run_directory_with_a_one_line_hint(tmp_path):
    (tmp_path / "one.toml").write_text(fig8_map("one", 1, 1))
    r = run_cli("run", tmp_path / "one.toml", "--out", tmp_path / "run", "--no-recordings")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "run" / "manifest.json").is_file()
    assert [line for line in r.stderr.splitlines() if line.startswith("hint: ")] == [
        "hint: `run --out DIR` is now `run --data DIR` (the run directory in every command); "
        "--out goes in the next release"]


def test_the_old_and_the_new_spelling_together_is_one_line(one_dof):
    r = run_cli("view", "exp", "--out", one_dof[0], "--data", one_dof[0], "--print")
    assert _one_line(r).startswith(f"error: --out {one_dof[0]}: the old spelling of --data")


# ---------------------------------------------------------------------------- view --web


def _group(pgid: int) -> list[tuple[int, str]]:
    """Every live process of a process group: (pid, command line), from /proc."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] != "Z" and int(fields[2]) == pgid:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                out.append((int(d.name), cmd))
        except (OSError, ValueError):
            continue
    return out


def _mentioning(text: str) -> list[int]:
    """Live processes whose command line names ``text`` (the run's recordings)."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if text.encode() in (d / "cmdline").read_bytes() and \
                        (d / "stat").read_text().rsplit(")", 1)[1].split()[0] != "Z":
                    found.append(int(d.name))
            except OSError:
                continue
    return found


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code", "when"), [(signal.SIGTERM, 143, "sent"),
                                                   (signal.SIGINT, 130, "started")])
def test_no_rerun_process_outlives_view_web(one_dof, sig, code, when):
    """`view --web` serves the web viewer without files (its server stays idle) and sends it the
    recordings; a signal once they were sent, or while they may still be on their way, ends the
    command and every process of the viewer's group."""
    run_dir = one_dof[0]
    proc = subprocess.Popen([sys.executable, "-m", "pipeline", "view", "exp", "--data", str(run_dir),
                             "--web"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "CI": "1"})
    try:
        line = ""
        deadline = time.monotonic() + 60
        while "viewer: pid" not in line and time.monotonic() < deadline:
            line = proc.stderr.readline()
        assert "viewer: pid" in line, line
        viewer = int(line.split("viewer: pid ")[1].split()[0])
        assert f"this command: pid {proc.pid}" in line
        deadline = time.monotonic() + 60  # the wrapper starts the viewer's server processes
        while not any("rerun" in cmd for _, cmd in _group(viewer)) and time.monotonic() < deadline:
            time.sleep(0.1)
        started = _group(viewer)
        assert any("rerun" in cmd for _, cmd in started), started
        assert not any(".rrd" in cmd for _, cmd in started), started  # sent, not loaded
        if when == "sent":
            while "sent" not in line and time.monotonic() < deadline:
                line = proc.stderr.readline()
            assert re.search(r"^web viewer: \d+ recording files? sent$", line.strip()), line
        proc.send_signal(sig)
        assert proc.wait(timeout=30) == code
        assert _group(viewer) == [] and _mentioning(str(run_dir / "recordings")) == []
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid, _ in _group(viewer) if "viewer" in locals() else []:
            os.kill(pid, signal.SIGKILL)


def test_the_readme_names_the_export_command():
    text = (ROOT / "README.md").read_text()
    assert "python -m pipeline export" in text and "--format joint_trajectory" in text
