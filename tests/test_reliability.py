"""A run directory survives what happens to real runs: races, signals, kills, damaged files.

Every test drives the real CLI in real processes (tests/runs.py)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from pipeline.rundir import MANIFEST, RECORDINGS, SHARDS, read_results
from tests.runs import ROOT, fig8_map, run_cli

VOLATILE = ["solve_time", "toppra_path_solve_time"]
pytestmark = pytest.mark.slow


def stable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=[c for c in VOLATILE if c in df]).reset_index(drop=True)


def _study(tmp_path: Path, name="rel", n=8, a=8, baselines=("williams",)) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(fig8_map(name, n, a, baselines=baselines))
    return p


def _start(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pipeline", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "CI": "1"})


def _children(pid: int) -> list[int]:
    out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(x) for x in out.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def _wait_for_shards(out: Path, k: int, proc: subprocess.Popen, timeout=120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if len(list((out / SHARDS).glob("chunk-*.parquet"))) >= k:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    pytest.fail("no shard appeared")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("ref")
    study = _study(d, baselines=("williams", "toppra_path"))
    out = d / "out"
    r = run_cli("run", study, "--out", out, "--workers", 2, env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    return study, out


def test_a_second_run_into_a_directory_in_use_is_refused_in_one_line(tmp_path):
    study = _study(tmp_path, "busy", n=16, a=16, baselines=("williams", "toppra_path"))
    out = tmp_path / "out"
    first = _start("run", study, "--out", out, "--workers", 1)
    _wait_for_shards(out, 1, first)
    for args in (("run", study), ("run", study, "--resume")):
        r = run_cli(*args, "--out", out, env={"CI": "1"})
        assert r.returncode == 2, r.stderr
        line = r.stderr.strip().splitlines()[-1]
        assert "is in use by another run (pid" in line and str(first.pid) in line
    assert first.wait(timeout=600) == 0
    df = read_results(out)
    assert len(df) == 256 and df["case_id"].is_unique
    assert json.loads((out / MANIFEST).read_text())["status"] == "complete"


def test_resume_needs_a_readable_manifest_of_the_same_study(reference, tmp_path):
    study, ref = reference
    out = tmp_path / "out"
    assert run_cli("run", study, "--out", out, "--no-recordings").returncode == 0
    other = _study(tmp_path, "rel", n=3, a=3)  # the same name, another grid
    r = run_cli("run", other, "--out", out, "--resume", "--no-recordings")
    assert r.returncode == 2 and "different study" in r.stderr.strip().splitlines()[-1]
    comment = tmp_path / "commented.toml"
    comment.write_text("# only a comment differs\n" + study.read_text())
    r = run_cli("run", comment, "--out", out, "--resume", "--no-recordings")
    assert r.returncode == 0, r.stderr
    for text in ("", "{not json"):
        (out / MANIFEST).write_text(text)
        r = run_cli("run", study, "--out", out, "--resume", "--no-recordings")
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "manifest.json" in r.stderr
    (out / MANIFEST).unlink()
    r = run_cli("run", study, "--out", out, "--resume", "--no-recordings")
    assert r.returncode == 2 and "no readable manifest.json" in r.stderr


def test_a_truncated_shard_is_recomputed_on_resume(reference, tmp_path):
    study, ref = reference
    out = tmp_path / "out"
    assert run_cli("run", study, "--out", out).returncode == 0
    shard = out / SHARDS / "chunk-00003.parquet"
    shard.write_bytes(shard.read_bytes()[:100])
    (out / SHARDS / ".chunk-00004.parquet.1.deadbeef.tmp").write_bytes(b"half")
    (out / RECORDINGS / ".chunk-00004.rrd.1.deadbeef.tmp").write_bytes(b"half")
    r = run_cli("run", study, "--out", out, "--resume")
    assert r.returncode == 0, r.stderr
    assert "7 chunks already complete" in r.stderr
    pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(ref)))
    assert not [f for f in out.rglob(".*.tmp")]
    assert json.loads((out / MANIFEST).read_text())["status"] == "complete"


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_workers_end_with_the_driver_and_resume_completes(reference, tmp_path, how):
    study, ref = reference
    out = tmp_path / "out"
    proc = _start("run", study, "--out", out, "--workers", 2)
    _wait_for_shards(out, 1, proc)
    workers = _children(proc.pid)
    assert workers
    proc.send_signal(getattr(signal, how))
    _, err = proc.communicate(timeout=60)
    if how == "SIGTERM":
        assert proc.returncode == 143, err
        assert "Traceback" not in err and "continue with --resume" in err
        assert json.loads((out / MANIFEST).read_text())["status"] == "interrupted"
    t0 = time.monotonic()
    while any(_alive(w) for w in workers) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    assert not [w for w in workers if _alive(w)], "a worker outlived the driver"
    r = run_cli("run", study, "--out", out, "--resume", env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(ref)))
    assert not [f for f in out.rglob(".*.tmp")]


def test_a_chunk_that_cannot_be_written_is_not_complete_and_resume_redoes_it(reference,
                                                                           tmp_path):
    """Recordings into a read-only directory, as root without the override capability."""
    study, ref = reference
    out = tmp_path / "out"
    (out / RECORDINGS).mkdir(parents=True)
    (out / RECORDINGS).chmod(0o555)
    cmd = ["setpriv", "--inh-caps=-dac_override,-fowner", "--bounding-set=-dac_override,-fowner",
           sys.executable, "-m", "pipeline", "run", str(study), "--out", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env={**os.environ, "CI": "1"},
                       timeout=300)
    if os.geteuid() == 0 and "setpriv" in r.stderr and r.returncode not in (0, 1):
        pytest.skip(f"setpriv cannot drop capabilities here: {r.stderr.strip()}")
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert "chunks could not be written" in lines[-1] and "--resume" in lines[-1]
    assert "Traceback" not in r.stderr
    assert not list((out / SHARDS).glob("*.parquet"))
    (out / RECORDINGS).chmod(0o755)
    r = run_cli("run", study, "--out", out, "--resume")
    assert r.returncode == 0, r.stderr
    assert "already complete" not in r.stderr
    pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(ref)))


def test_an_unusable_out_is_one_line_and_leaves_nothing(reference, tmp_path):
    study, _ = reference
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for out in (a_file, a_file / "below"):
        r = run_cli("run", study, "--out", out)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "--out" in r.stderr
    r = run_cli("run", study, "--out", tmp_path / "new", "--backend", "dask", "--scheduler",
                "tcp://127.0.0.1:9")
    assert r.returncode == 2 and "cannot reach" in r.stderr, r.stderr
    assert not (tmp_path / "new").exists()
