"""Running a study: chunks, resume, the manifest, and what survives an interruption.

A run owns its directory (``pipeline.rundir``) for its whole life through an exclusive lock: a
second run or resume of the same directory is refused in one line.  The chunking depends on the
number of cases only (one problem per chunk in a design study), so ``--resume`` with other
workers or another backend skips exactly the complete chunks.  A chunk is complete when its
shard exists and reads back; the worker renames the chunk's recording into place before the
shard is written (by the worker on this machine, by the driver for a remote dask cluster and
for bisected chunks), so the shard marks completion.  Ctrl-C, SIGTERM or ``kill -9`` lose at
most the chunks in flight; the workers end with the driver.  A chunk that raises (an I/O error)
gets no shard: the run ends with :class:`pipeline.errors.RunFailed` and ``--resume`` redoes it.
Where chunks run, and what happens when a worker dies, is :mod:`pipeline.run.executors`.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
import uuid
from collections import Counter
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import pandas as pd

from .. import interrupts
from ..errors import RunError, RunFailed, one_line
from ..rundir import (
    LOCK,
    MANIFEST,
    RECORDINGS,
    SHARDS,
    RunLock,
    output_dir,
    read_manifest,
    read_results,
    recording_path,
    remove_leftovers,
    shard_path,
    shard_problem,
    write_manifest,
    write_shard,
)
from ..study.schema import INVALID
from .cases import conform, preload, shard_columns, solve_chunk
from .executors import Backend, run_chunks
from .progress import Progress
from .tally import counted

__all__ = ["RunSummary", "run_study", "chunk_size_for", "output_dir", "read_results",
           "study_identity", "RunError"]

OK_STATUS = ("exact", "converged")


def chunk_size_for(n_cases: int, cheap: bool = False) -> int:
    """Cases per chunk: about 64 chunks of 8 to 500 cases (a chunk amortizes its fixed costs:
    the metrics' refinement passes, its table and one recording file); for ``cheap`` cases (the
    homotopy alone, ~0.1 ms a case) about 8 chunks of up to 4,000, so that those fixed costs
    (~20 ms a chunk, ~20 ms more with a recording file) stay small next to the solving.  Depends
    only on the study, so that ``--resume`` with other workers or backends finds the same chunks
    (a resumed run keeps the chunk size its manifest states)."""
    if cheap:
        return max(8, min(4000, math.ceil(n_cases / 8)))
    return max(8, min(500, math.ceil(n_cases / 64)))


@dataclass
class RunSummary:
    out: Path
    n_cases: int
    n_chunks: int
    skipped_chunks: int
    counts: dict
    seconds: float


@functools.lru_cache(maxsize=1)
def _versions() -> dict:
    out = {"python": sys.version.split()[0]}
    for pkg in ("iostv-hf-pipeline", "numpy", "scipy", "pandas", "pyarrow", "rerun-sdk",
                "toppra", "ruckig", "dask", "distributed"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


def _git_commit() -> str | None:
    try:
        here = Path(__file__).resolve().parent
        r = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                           text=True, timeout=5)
        return r.stdout.strip() or None if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def _study_hash(study) -> str:
    return hashlib.sha256(study.source_text.encode()).hexdigest()


def study_identity(study, cases: pd.DataFrame) -> str:
    """What makes two study files the same run: the name, kind, baselines and every case (its
    id hashes its inputs, limits, solver and sampling), not comments or formatting."""
    h = hashlib.sha256(json.dumps({"name": study.name, "kind": study.kind,
                                   "baselines": study.baselines}, sort_keys=True).encode())
    h.update("\n".join(cases["case_id"].tolist()).encode())  # not element by element (arrow)
    return h.hexdigest()


def recording_id_for(study) -> str:
    """Stable across resumes: derived from the study's name and text."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"iostv-hf:{study.name}:{_study_hash(study)}"))


@dataclass(frozen=True)
class Written:
    """What a worker returns for a chunk whose shard it wrote itself: its row counts, and
    its rows by status."""
    rows: int
    bad: int
    counts: dict


def _bad(rows: pd.DataFrame) -> int:
    return int((~rows["status"].isin(OK_STATUS)).sum())


def _status_counts(rows: pd.DataFrame) -> Counter:
    return Counter({str(k): int(v) for k, v in rows["status"].value_counts().items()})


def _run_chunk(index: int, cases: pd.DataFrame, baselines: dict, kind: str,
               rec_path: str | None, recording_id: str,
               shard: str | None = None) -> tuple[int, pd.DataFrame | Written]:
    """Worker entry point: solve one chunk (and write its recording, with the viewer's layout
    in every file: the web viewer loads files in any order, and one without it first gets
    Rerun's automatic layout).  Given ``shard``, the worker writes the shard too (after the
    recording) and returns only the counts: the driver neither unpickles nor writes the rows,
    and the worker does not wait for it between chunks."""
    recording = (rec_path, recording_id) if rec_path else None
    rows = solve_chunk(cases, baselines, recording, kind)
    if shard is None:
        return index, rows
    write_shard(Path(shard), rows)
    return index, Written(len(rows), _bad(rows), _status_counts(rows))


def _failed_rows(cases: pd.DataFrame, message: str, study) -> pd.DataFrame:
    """The rows of cases whose chunk could not be solved: ``failed``; a case outside the domain
    (``[grid] invalid = "skip"``) stays ``invalid``, as its chunk would have made it."""
    rows = cases.copy()
    rows["status"] = "failed"
    rows["message"] = message
    if INVALID in rows:
        bad = rows[INVALID].ne("")
        rows.loc[bad, "status"], rows.loc[bad, "message"] = "invalid", rows[INVALID][bad]
    return conform(rows, [c for c in cases.columns if c != INVALID], study.baselines, study.kind)


@contextlib.contextmanager
def _sigterm_interrupts():
    """SIGINT and SIGTERM raise (:mod:`pipeline.interrupts`) in the driver while it runs: as
    they do from the start of ``python -m pipeline``; a library caller's handlers come back."""
    if interrupts.installed() or threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    interrupts.clear()
    interrupts.install()
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _history(out: Path, study, identity: str, resume: bool, started: str) -> dict:
    """Check that ``out`` may take this run; the start times to keep in the manifest."""
    has_shards = (out / SHARDS).is_dir() and any((out / SHARDS).glob("*.parquet"))
    try:
        old = read_manifest(out)
    except (OSError, ValueError) as err:
        if not resume:
            raise RunError(f"{out} already holds a run: use --resume to continue it, or --data "
                           "for a new directory (or delete it)") from None
        raise RunError(f"--resume: {out}/manifest.json is unreadable ({one_line(err)}): cannot "
                       "tell which study it holds; delete the directory to start again") from None
    if old is None and not has_shards:
        return {"started": started}
    if not resume:
        raise RunError(f"{out} already holds a run: use --resume to continue it, or --data "
                       "for a new directory (or delete it)")
    if not isinstance(old, dict) or not old.get("study"):
        raise RunError(f"--resume: {out} has no readable manifest.json: cannot tell which study "
                       "its results are of; delete the directory to start again")
    same = (old.get("study_identity") == identity if "study_identity" in old
            else old.get("study_sha256") == _study_hash(study))
    if not same:
        raise RunError(f"--resume: {out} holds a run of a different study "
                       f"({old.get('study_file') or old.get('study')}): resume needs the same "
                       "cases, baselines and settings")
    out_ = {"started": old.get("started", started), "resumed": [*old.get("resumed", []), started]}
    if isinstance(old.get("chunk_size"), int) and old["chunk_size"] > 0:
        out_["chunk_size"] = old["chunk_size"]  # its chunks, whatever today's chunking rule
    return out_


def run_study(study, out=None, *, workers: int | None = None, backend: str = "process",
              scheduler: str | None = None, resume: bool = False, recordings: bool = True,
              progress_stream=None) -> RunSummary:
    """Solve every case of ``study`` and write shards, recordings and the manifest.

    Raises :class:`RunError` when the directory is in use by another run, holds another run
    (without ``resume``) or a different study (with ``resume``), or the dask scheduler cannot
    be reached; :class:`RunFailed` when chunks could not be written (resumable).
    """
    out = output_dir(study, out)
    created = not out.exists()
    lock = RunLock(out)
    try:
        lock.acquire()
    except FileNotFoundError as err:
        raise RunError(f"--data {out}: cannot create the directory ({one_line(err)})") from None
    except OSError as err:
        raise RunError(f"--data {out}: not a writable directory ({one_line(err)})") from None
    try:
        with _sigterm_interrupts():
            return _run(study, out, workers, backend, scheduler, resume, recordings,
                        progress_stream)
    except (RunError, KeyboardInterrupt):
        if created and not (out / MANIFEST).exists():  # refused or interrupted before
            with contextlib.suppress(OSError):  # anything was written: leave no directory
                for d in (out / SHARDS, out / RECORDINGS):
                    if d.is_dir():
                        d.rmdir()
                (out / LOCK).unlink()
                out.rmdir()
        raise
    finally:
        lock.release()


def _run(study, out, workers, backend, scheduler, resume, recordings, progress_stream):
    t0 = time.monotonic()
    started = datetime.now(UTC).isoformat()
    cases = study.cases()
    N = len(cases)
    cheap = study.kind in ("cases", "sweep") and not any(study.baselines.values())
    size = 1 if study.design is not None else chunk_size_for(N, cheap)  # a design takes seconds
    identity = study_identity(study, cases)
    history = _history(out, study, identity, resume, started)
    size = history.pop("chunk_size", None) or size  # a resumed run keeps its own chunks
    workers = workers or os.cpu_count() or 1
    import pyarrow.parquet  # noqa: F401  # the shards' writer: imported once, before workers fork

    from ..core import kernels  # compiled (or loaded from numba's cache) once, before workers fork

    kernels.warm_up()  # its import said so on a terminal if this compiles (~15 s once)
    if backend == "process":  # a pool forks its workers: they inherit what is imported here
        preload(study)
    be = Backend(backend, workers, scheduler)
    try:
        be.connect()  # an unreachable scheduler fails before anything is written
        return _run_chunks(study, out, be, cases, size, history, identity, recordings,
                           progress_stream, t0)
    finally:
        be.close()


def _complete_chunks(out: Path, n_chunks: int, columns: list[str], stream) -> set[int]:
    """The chunks a resumed run keeps: a shard that does not read back, or has other columns
    than the study's (a note says so), is deleted, to be redone."""
    complete = set()
    for i in range(n_chunks):
        path = shard_path(out, i)
        problem = shard_problem(path, columns)
        if problem is None:
            complete.add(i)
        elif problem != "missing":
            if problem not in ("unreadable", "empty"):
                print(f"{path}: {problem}: it is run again", file=stream, flush=True)
            path.unlink()
    return complete


def _write_manifest(out: Path, manifest: dict) -> None:
    """The manifest, whole (a signal meanwhile is delivered after it); RunFailed when it cannot
    be written (a full disk)."""
    try:
        with interrupts.deferred():
            write_manifest(out, manifest)
    except OSError as err:
        raise RunFailed(f"{err.strerror or err}: the chunks written are kept: fix the cause "
                        "and run again with --resume") from None


def _run_chunks(study, out, be, cases, size, history, identity, recordings, progress_stream,
                t0):
    N = len(cases)
    n_chunks = math.ceil(N / size)
    stream = progress_stream or sys.stderr
    shards_dir, rec_dir = out / SHARDS, out / RECORDINGS
    shards_dir.mkdir(parents=True, exist_ok=True)
    if recordings:
        rec_dir.mkdir(parents=True, exist_ok=True)
    columns = shard_columns(cases.columns, study.baselines, study.kind)
    complete = _complete_chunks(out, n_chunks, columns, stream)
    remove_leftovers(out, complete)
    manifest = {
        "study": study.name, "kind": study.kind, "description": study.description,
        "study_file": str(study.source_path) if study.source_path else None,
        "study_path": str(study.source_path.resolve()) if study.source_path else None,
        "study_sha256": _study_hash(study), "study_identity": identity,
        "study_text": study.source_text, "grid_invalid": study.invalid,
        "versions": dict(_versions()), "git_commit": _git_commit(),
        **history, "finished": None, "status": "running", "pid": os.getpid(),
        "backend": be.name, "workers": be.workers, "scheduler": be.scheduler,
        "recordings": recordings, "recording_id": recording_id_for(study),
        "application_id": "iostv-hf", "n_cases": N, "chunk_size": size, "n_chunks": n_chunks,
        "columns": columns, "counts": {},
    }
    try:
        _write_manifest(out, manifest)
        errors, counts, skipped = _solve_chunks(study, out, be, cases, size, complete,
                                                manifest, recordings, stream)
        interrupts.check()  # a signal whose exception library code swallowed is not lost
    except BaseException as err:  # Ctrl-C, SIGTERM, or an I/O error: say so, keep the shards
        status = "interrupted" if isinstance(err, KeyboardInterrupt) else f"failed: {one_line(err)}"
        manifest.update(status=status, finished=datetime.now(UTC).isoformat())
        with contextlib.suppress(RunFailed):  # the disk is full: the first error is the news
            _write_manifest(out, manifest)
        if isinstance(err, OSError):  # a shard the driver writes (rows from a remote cluster)
            raise RunFailed(f"{one_line(err)}; the other chunks are kept: fix the cause and run "
                            "again with --resume") from None
        raise
    remove_leftovers(out, {i for i in range(n_chunks) if i not in errors})
    manifest.update(finished=datetime.now(UTC).isoformat(),
                    counts={k: int(v) for k, v in counts.most_common()},
                    seconds=round(time.monotonic() - t0, 3))
    if errors:
        first = next(iter(errors.values()))
        manifest.update(status=f"failed: {len(errors)} of {n_chunks} chunks not written",
                        chunk_errors={str(k): v for k, v in errors.items()})
        _write_manifest(out, manifest)
        raise RunFailed(f"{len(errors)} of {n_chunks} chunks could not be written (first: "
                        f"{first}); the other chunks are kept: fix the cause and run again with "
                        "--resume")
    manifest.update(status="complete")
    _write_manifest(out, manifest)
    return RunSummary(out, N, n_chunks, skipped, manifest["counts"], time.monotonic() - t0)


def _solve_chunks(study, out, be, cases, size, complete, manifest, recordings, stream):
    """Run the chunks not ``complete``: ``(errors, counts by status, chunks skipped)``."""
    N = len(cases)
    n_chunks = math.ceil(N / size)
    chunks = {i: cases.iloc[i * size:(i + 1) * size] for i in range(n_chunks) if i not in complete}
    skipped = n_chunks - len(chunks)
    done_cases = sum(min(size, N - i * size) for i in complete)
    print(f"{study.name}: {counted(N, 'case')} in {counted(n_chunks, 'chunk')} of {size}"
          + (f", {counted(skipped, 'chunk')} already complete" if skipped else "")
          + f"; {counted(be.workers, 'worker')} ({be.name})", file=stream, flush=True)
    prog = Progress(N, done_cases, stream)
    rid = manifest["recording_id"]

    # On this machine (processes, a LocalCluster) a whole chunk's worker writes its shard; a
    # remote cluster's rows come back to the driver (its nodes need not share the directory),
    # and so do a bisected piece's, to be joined.
    local = be.name == "process" or not be.scheduler

    def submit(ex, i, frame, part):
        path = str(recording_path(out, i, part)) if recordings else None
        shard = str(shard_path(out, i)) if part is None and local else None
        with interrupts.deferred():  # a process pool forks its workers here
            return ex.submit(_run_chunk, i, frame, study.baselines, study.kind, path, rid, shard)

    # the manifest's counts: the chunks done before (a resumed run) read back, the others as
    # they finish (not the whole table read again at the end)
    counts = Counter()
    for i in complete:
        counts += _status_counts(pd.read_parquet(shard_path(out, i), columns=["status"]))

    def finish(i, rows):
        nonlocal counts
        interrupts.check()
        if isinstance(rows, Written):
            bad = rows.bad
            counts += rows.counts
        else:
            write_shard(shard_path(out, i), rows)
            bad = _bad(rows)
            counts += _status_counts(rows)
        prog.update(len(chunks[i]), bad)  # a design study's chunk has more rows than cases

    try:
        errors = run_chunks(be, chunks, submit, finish,
                            lambda frame, msg: _failed_rows(frame, msg, study))
    finally:
        prog.close()
    return errors, counts, skipped
