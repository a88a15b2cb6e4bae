"""A run directory survives what happens to real runs: races, signals, kills, damaged files.

Every test drives the real CLI in real processes (tests/support/runs.py)."""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import pandas as pd
import pytest

from pipeline.errors import RunError
from pipeline.rundir import LOCK, MANIFEST, RECORDINGS, SHARDS, RunLock, read_results
from tests.support import startup
from tests.support.runs import ROOT, fig8_map, run_cli

VOLATILE = ["solve_time", "toppra_path_solve_time"]
pytestmark = pytest.mark.slow


def stable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=[c for c in VOLATILE if c in df]).reset_index(drop=True)


def _study(tmp_path: Path, name="rel", n=8, a=8, baselines=("williams",)) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(fig8_map(name, n, a, baselines=baselines))
    return p


def _start(*args, job: bool = False) -> subprocess.Popen:
    """``python -m pipeline ARGS`` in a new interpreter; ``job``: in a process group of its own,
    as a shell starts a job (Ctrl-Z stops the whole group)."""
    return subprocess.Popen([sys.executable, "-m", "pipeline", *map(str, args)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "CI": "1"}, process_group=0 if job else None)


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


def _reference(d: Path, baselines) -> tuple[Path, Path]:
    study = _study(d, baselines=baselines)
    out = d / "out"
    r = run_cli("run", study, "--data", out, "--workers", 2, env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    return study, out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An 8 x 8 grid around Figure 8 with Williams (64 cases, 8 chunks), run whole: what a run
    damaged, refused or resumed must give back."""
    return _reference(tmp_path_factory.mktemp("ref"), ("williams",))


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory):
    """The same grid with toppra too (~0.1 s a case): a run still going after its first shard,
    for the tests that interrupt one there."""
    return _reference(tmp_path_factory.mktemp("long-ref"), ("williams", "toppra_path"))


def _state(pid: int) -> str:
    """The process's state letter (``/proc/PID/stat``: R, S, T stopped, Z ...)."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    return stat[stat.rindex(")") + 2]


def test_a_second_run_into_a_directory_in_use_is_refused_in_one_line(tmp_path):
    """A run suspended mid-way (Ctrl-Z: SIGTSTP to its job, driver and workers) still holds its
    directory: a second run there, and a resume, are refused in one line naming its pid; once
    continued (SIGCONT, ``fg``) it completes with nothing lost."""
    # 32 cases in 4 chunks: after the first shard the run has seconds to go, and the job is
    # stopped within the next poll; a refused call (forked from the tests' zygote) takes a few
    # hundredths of a second
    study = _study(tmp_path, "busy", n=8, a=4, baselines=("williams", "toppra_path"))
    out = tmp_path / "out"
    first = _start("run", study, "--data", out, "--workers", 1, job=True)
    try:
        _wait_for_shards(out, 1, first)
        os.killpg(first.pid, signal.SIGTSTP)
        t0 = time.monotonic()
        while _state(first.pid) != "T":
            assert time.monotonic() - t0 < 10, f"not stopped: {_state(first.pid)}"
            time.sleep(0.01)
        assert len(list((out / SHARDS).glob("chunk-*.parquet"))) < 4  # stopped mid-run
        for args in (("run", study), ("run", study, "--resume")):
            r = run_cli(*args, "--data", out, env={"CI": "1"})
            assert r.returncode == 2, r.stderr
            line = r.stderr.strip().splitlines()[-1]
            assert "is in use by another run (pid" in line and str(first.pid) in line
    finally:
        os.killpg(first.pid, signal.SIGCONT)
    assert first.wait(timeout=600) == 0, first.communicate()
    df = read_results(out)
    assert len(df) == 32 and df["case_id"].is_unique
    assert json.loads((out / MANIFEST).read_text())["status"] == "complete"


def test_resume_needs_a_readable_manifest_of_the_same_study(reference, tmp_path):
    study, ref = reference
    out = tmp_path / "out"
    assert run_cli("run", study, "--data", out, "--no-recordings").returncode == 0
    other = _study(tmp_path, "rel", n=3, a=3)  # the same name, another grid
    r = run_cli("run", other, "--data", out, "--resume", "--no-recordings")
    assert r.returncode == 2 and "different study" in r.stderr.strip().splitlines()[-1]
    comment = tmp_path / "commented.toml"
    comment.write_text("# only a comment differs\n" + study.read_text())
    r = run_cli("run", comment, "--data", out, "--resume", "--no-recordings")
    assert r.returncode == 0, r.stderr
    for text in ("", "{not json"):
        (out / MANIFEST).write_text(text)
        r = run_cli("run", study, "--data", out, "--resume", "--no-recordings")
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "manifest.json" in r.stderr
    (out / MANIFEST).unlink()
    r = run_cli("run", study, "--data", out, "--resume", "--no-recordings")
    assert r.returncode == 2 and "no readable manifest.json" in r.stderr


def test_a_truncated_shard_is_recomputed_on_resume(reference, tmp_path):
    study, ref = reference
    out = tmp_path / "out"
    assert run_cli("run", study, "--data", out).returncode == 0
    shard = out / SHARDS / "chunk-00003.parquet"
    shard.write_bytes(shard.read_bytes()[:100])
    (out / SHARDS / ".chunk-00004.parquet.1.deadbeef.tmp").write_bytes(b"half")
    (out / RECORDINGS / ".chunk-00004.rrd.1.deadbeef.tmp").write_bytes(b"half")
    r = run_cli("run", study, "--data", out, "--resume")
    assert r.returncode == 0, r.stderr
    assert "7 chunks already complete" in r.stderr
    pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(ref)))
    assert not [f for f in out.rglob(".*.tmp")]
    assert json.loads((out / MANIFEST).read_text())["status"] == "complete"


@pytest.mark.parametrize("how", ["SIGTERM", "SIGKILL"])
def test_workers_end_with_the_driver_and_resume_completes(long_reference, tmp_path, how):
    study, ref = long_reference
    out = tmp_path / "out"
    proc = _start("run", study, "--data", out, "--workers", 2)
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
    r = run_cli("run", study, "--data", out, "--resume", env={"CI": "1"})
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
           sys.executable, "-m", "pipeline", "run", str(study), "--data", str(out)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env={**os.environ, "CI": "1"},
                       timeout=300)
    if os.geteuid() == 0 and "setpriv" in r.stderr and r.returncode not in (0, 1):
        pytest.skip(f"setpriv cannot drop capabilities here: {r.stderr.strip()}")
    assert r.returncode == 1, r.stderr
    lines = _stderr_lines_are_ours(r.stderr, "rel")  # not one of Rerun's WARN lines (61 were)
    assert "chunks could not be written" in lines[-1] and "--resume" in lines[-1]
    assert f"cannot write {out / RECORDINGS}" in lines[-1] and "Permission denied" in lines[-1]
    assert not list((out / SHARDS).glob("*.parquet"))
    (out / RECORDINGS).chmod(0o755)
    r = run_cli("run", study, "--data", out, "--resume")
    assert r.returncode == 0, r.stderr
    assert "already complete" not in r.stderr
    pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(ref)))


def test_an_unusable_out_is_one_line_and_leaves_nothing(reference, tmp_path):
    study, _ = reference
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for out in (a_file, a_file / "below"):
        r = run_cli("run", study, "--data", out)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert "--data" in r.stderr
    r = run_cli("run", study, "--data", tmp_path / "new", "--backend", "dask", "--scheduler",
                "tcp://127.0.0.1:9", env={"CI": "1", "PIPELINE_DASK_CONNECT_TIMEOUT": "2"})
    assert r.returncode == 2 and "cannot reach" in r.stderr, r.stderr
    assert not (tmp_path / "new").exists()


# --- a write that cannot finish: a full file system ------------------------------------------

@contextlib.contextmanager
def _small_disk(path: Path, size: str):
    """A real file system of ``size`` at ``path`` (tmpfs; as root with CAP_SYS_ADMIN, as on this
    machine and in CI); ``grow()`` frees space on it.  Without mount rights: the same faults from
    a per-file size limit (RLIMIT_FSIZE in the child, SIGXFSZ ignored: writes past it fail with
    EFBIG), and ``grow()`` lifts it."""
    path.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                             capture_output=True).returncode == 0
    state = {"limit": None if mounted else 120_000}

    def grow():
        if mounted:
            subprocess.run(["mount", "-o", "remount,size=256m", str(path)], check=True)
        state["limit"] = None

    def preexec():
        if state["limit"] is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (state["limit"], state["limit"]))

    try:
        yield grow, preexec, "No space left on device" if mounted else "File too large"
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(path)], check=False)


def _stderr_lines_are_ours(err: str, study_name: str) -> list[str]:
    """Every stderr line is the run's own (start line, progress, one error), none Rerun's."""
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert all(line.startswith((f"{study_name}: ", "error: ")) or "cases/s" in line
               for line in lines), err
    return lines


def test_a_full_disk_fails_its_chunks_in_one_line_never_hangs_and_resume_completes(reference,
                                                                                   tmp_path):
    study, ref = reference
    with _small_disk(tmp_path / "disk", "500k") as (grow, preexec, reason):
        out = tmp_path / "disk" / "out"
        cmd = [sys.executable, "-m", "pipeline", "run", str(study), "--data", str(out),
               "--workers", "2"]
        env = {**os.environ, "CI": "1", "PIPELINE_RECORDING_TIMEOUT": "10"}
        t0 = time.monotonic()
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env, timeout=240,
                           preexec_fn=preexec)
        seconds = time.monotonic() - t0
        assert r.returncode == 1, r.stderr
        lines = _stderr_lines_are_ours(r.stderr, "rel")
        last = lines[-1]
        assert last.startswith("error: ") and "chunks could not be written" in last, last
        assert f"cannot write {out}" in last and reason in last and "--resume" in last, last
        assert [line for line in lines if line.startswith("error: ")] == [last]
        assert seconds < 120, f"{seconds:.0f} s: a write that cannot finish waited"
        grow()
        r = subprocess.run(cmd + ["--resume"], cwd=ROOT, capture_output=True, text=True, env=env,
                           timeout=300, preexec_fn=preexec)
        assert r.returncode == 0, r.stderr
        pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(ref)))
        assert json.loads((out / MANIFEST).read_text())["status"] == "complete"
        assert not [f for f in out.rglob(".*.tmp")]
        assert sorted(f.name for f in (out / RECORDINGS).iterdir()) == sorted(
            f.name for f in (ref / RECORDINGS).iterdir())


# --- report and resume check the run against its manifest -----------------------------------

def _copy(ref: Path, tmp_path: Path) -> Path:
    out = tmp_path / "copy"
    shutil.copytree(ref, out)
    (out / LOCK).unlink(missing_ok=True)
    return out


def _drop_column(shard: Path, column: str) -> None:
    pd.read_parquet(shard).drop(columns=[column]).to_parquet(shard, index=False)


@pytest.mark.parametrize("damage", ["one", "two", "all", "column"])
def test_report_names_the_missing_or_damaged_chunks_in_one_line(reference, tmp_path, damage):
    _, ref = reference
    out = _copy(ref, tmp_path)
    shards = out / SHARDS
    if damage == "column":
        _drop_column(shards / "chunk-00005.parquet", "zeta")
    else:
        gone = {"one": [3], "two": [3, 6], "all": range(8)}[damage]
        for i in gone:
            (shards / f"chunk-{i:05d}.parquet").unlink()
    r = run_cli("report", "rel", "--data", out, "--out", tmp_path / "rep")
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    line = r.stderr.strip()
    expected = {
        "one": f"error: {out}: 1 of 8 chunks missing (chunk-00003): run again with --resume",
        "two": f"error: {out}: 2 of 8 chunks missing (chunk-00003, chunk-00006): run again "
               "with --resume",
        "all": f"error: {out}: no results.parquet (run `python -m pipeline run {ref.parent}"
               "/rel.toml` first)",
        "column": f"error: {out}: 1 of 8 chunks missing or damaged (chunk-00005 lacks column "
                  "zeta): run again with --resume"}[damage]
    assert line == expected
    assert not (tmp_path / "rep").exists()


def test_resume_redoes_a_missing_shard_and_one_with_a_wrong_schema(reference, tmp_path):
    study, ref = reference
    out = _copy(ref, tmp_path)
    (out / SHARDS / "chunk-00003.parquet").unlink()
    _drop_column(out / SHARDS / "chunk-00005.parquet", "zeta")
    r = run_cli("run", study, "--data", out, "--resume", env={"CI": "1"})
    assert r.returncode == 0, r.stderr
    assert "6 chunks already complete" in r.stderr, r.stderr
    assert f"{out / SHARDS / 'chunk-00005.parquet'}: lacks column zeta: it is run again" in r.stderr
    pd.testing.assert_frame_equal(stable(read_results(out)), stable(read_results(ref)))
    r = run_cli("report", "rel", "--data", out, "--out", tmp_path / "rep")
    assert r.returncode == 0, r.stderr


# --- the run lock names its holder ----------------------------------------------------------

_HOLDER = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT, 0o644)
fcntl.flock(fd, fcntl.LOCK_EX)
print("locked", flush=True)
time.sleep(0.3)  # the moment between taking the lock and writing the pid
pid = f"{os.getpid()}\\n".encode()
os.pwrite(fd, pid, 0)
os.ftruncate(fd, len(pid))
time.sleep(30)
"""


def test_a_refused_run_names_the_pid_of_the_run_holding_the_lock(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK).write_text("4194303\n")  # a finished run's pid (no such process)
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER, str(out / LOCK)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunError) as err:
            RunLock(out).acquire()
        assert f"is in use by another run (pid {holder.pid})" in str(err.value)
    finally:
        holder.kill()
        holder.wait()


# --- signals at any moment of start-up or of the run -----------------------------------------

def _handles_sigterm(pid: int) -> bool:
    """Whether the process catches SIGTERM (its ``SigCgt`` mask): pipeline/__main__.py installs
    the handlers of SIGINT, then SIGTERM, before its first heavy import; before that only the
    interpreter's own start-up (site.py, .pth files) has run."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


def _signal_masks(pid: int) -> str:
    """The process's signal masks (a failure's message says where its start-up was)."""
    with contextlib.suppress(OSError):
        return " ".join(line.replace("\t", "") for line in Path(f"/proc/{pid}/status")
                        .read_text().splitlines() if line.startswith(("SigBlk", "SigIgn", "SigCgt")))
    return "gone"


def _finished_before(manifest: dict, sent: float) -> bool:
    return (manifest.get("finished") is not None
            and datetime.fromisoformat(manifest["finished"]).timestamp() <= sent + 0.05)


def test_sigint_and_sigterm_at_any_moment_end_in_one_line_and_are_never_lost(tmp_path):
    """A signal at 0.15 .. 2 s after the start of a real ``python -m pipeline run`` (imports,
    the study, the kernels' cache, the pool) or 0 .. 1.5 s after its manifest or its first
    shard appeared (the chunks, the end): exit 130 or 143 with one line, the manifest (if
    written) ``interrupted``; exit 0 only for a run that had finished (or whose SIGINT site.py swallowed:
    :func:`tests.support.startup.site_swallowed`).  Death by the signal only
    while the interpreter starts, before this package's first line (seen from /proc: SIGTERM
    not yet caught)."""
    study = tmp_path / "sig.toml"
    study.write_text(fig8_map("sig", 8, 4))  # 4 chunks of 8 cases
    when = [("start", 0.15), ("start", 0.3), ("start", 0.6), ("start", 1.0), ("start", 2.0),
            ("manifest", 0.0), ("manifest", 0.3), ("shard", 0.0), ("shard", 0.5),
            ("shard", 1.5)]
    runs = [(trigger, delay, signal.SIGINT if i % 4 in (0, 3) else signal.SIGTERM)
            for i, (trigger, delay) in enumerate(when)]
    results, masks = [], {}
    for batch in (runs[:5], runs[5:]):  # five runs at once: the test stays < 60 s
        procs = []
        for trigger, delay, sig in batch:
            out = tmp_path / f"out-{trigger}-{delay}"
            procs.append([_start("run", study, "--data", out, "--workers", 1, "--no-recordings"),
                          out, trigger, delay, sig, time.time(), None])
        waiting = list(procs)
        deadline = time.monotonic() + 120
        while waiting and time.monotonic() < deadline:
            for p in list(waiting):
                proc, out, trigger, delay, sig, started, seen = p
                if proc.poll() is not None:  # ended before its signal
                    waiting.remove(p)
                    results.append((proc, out, f"{trigger} + {delay} s", sig, None, True))
                    continue
                if seen is None:
                    if trigger == "start":
                        seen = p[6] = started
                    elif ((out / MANIFEST).exists() if trigger == "manifest"
                          else any((out / SHARDS).glob("chunk-*.parquet"))):
                        seen = p[6] = time.time()
                if seen is not None and time.time() >= seen + delay:
                    ours = _handles_sigterm(proc.pid)
                    masks[proc.pid] = _signal_masks(proc.pid)
                    sent = time.time()
                    proc.send_signal(sig)
                    waiting.remove(p)
                    results.append((proc, out, f"{trigger} + {delay} s", sig, sent, ours))
            time.sleep(0.005)
        for proc, *_ in procs:
            proc.wait(timeout=120)
    # after start-up had begun (past the interpreter's own), the handlers were there until the
    # command returned (then signals are ignored: the run is complete, checked below)
    assert all(ours or p.poll() == 0 for p, _, at, _, _, ours in results
               if not at.startswith("start")), results
    assert any(ours for _, _, at, _, _, ours in results if at.startswith("start")), results
    for proc, out, at, sig, sent, ours in results:
        raw = proc.stderr.read()
        swallowed, err = startup.site_swallowed(raw)  # the signal is lost there
        where = (f"{sig.name} at {at}: exit {proc.returncode}, SIGTERM caught then: {ours} "
                 f"({masks.get(proc.pid)})\n{raw}")
        manifest = json.loads((out / MANIFEST).read_text()) if (out / MANIFEST).exists() else None
        if not ours and (proc.returncode == -sig or err.startswith(
                startup.FATAL_AT_INIT)):  # the interpreter's own start-up,
            assert manifest is None, where  # before any code of this package ran (site.py)
            continue
        if proc.returncode == 0:  # it had ended before the signal came
            assert manifest is not None and manifest["status"] == "complete", where
            assert sent is None or swallowed or _finished_before(manifest, sent), where
            continue
        assert proc.returncode == (130 if sig == signal.SIGINT else 143), where
        lines = _stderr_lines_are_ours(err.replace("interrupted", "error: interrupted"), "sig")
        assert len([line for line in lines if "interrupted" in line]) == 1, where
        assert all("interrupted" in line for line in lines if line.startswith("error: ")), where
        if manifest is not None:
            assert manifest["status"] == "interrupted" or (
                manifest["status"] == "complete" and _finished_before(manifest, sent)), where
    stages = {("manifest" if (out / MANIFEST).exists() else "start-up") for _, out, *_ in results}
    assert stages == {"start-up", "manifest"}, stages  # both were hit
