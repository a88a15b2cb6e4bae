"""Running a study: chunks, executors, atomic shards, resume, manifest and progress.

Layout of an output directory ``data/<name>/``::

    manifest.json                  provenance, chunking, counts by status (written atomically)
    results.parquet/chunk-00000.parquet ...   one shard per chunk, each written atomically
    recordings/chunk-00000.rrd ... one Rerun file per chunk, same application and recording id

The runner is written against :class:`concurrent.futures.Executor`: the process pool (default) and
dask.distributed's executor share one code path. The chunking depends on the number of cases only
(one problem per chunk in a design study), so ``--resume`` with other workers or another backend
skips exactly the chunks that are complete. A chunk is complete when its shard (and, with
recordings, its ``.rrd``) exists; both are renamed into place only when whole, so Ctrl-C or ``kill
-9`` loses at most the chunks in flight. Multi-node dask runs need ``recordings/`` on a directory
shared by the workers and the driver; shards and the manifest are written by the driver and need
nothing shared.

Worker death (OOM, a signal) breaks a process pool or makes dask report a killed worker; the
chunks that were in flight are then retried one at a time on a fresh worker, bisected down to
the case that kills it, which becomes a row with status ``"failed"``.
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing as mp
import os
import subprocess
import sys
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import pandas as pd

from .cases import conform, solve_chunk
from .errors import RunError, one_line
from .rundir import (
    MANIFEST,
    RECORDINGS,
    SHARDS,
    output_dir,
    read_results,
    recording_path,
    shard_path,
    write_manifest,
    write_shard,
)

__all__ = ["RunSummary", "run_study", "chunk_size_for", "output_dir", "read_results", "RunError"]

#: Retries of a chunk on a fresh worker before it is bisected.
ATTEMPTS = 2



def chunk_size_for(n_cases: int) -> int:
    """Cases per chunk: about 64 chunks of 8 to 500 cases (a chunk amortizes its fixed costs:
    the metrics' refinement passes and one recording file)."""
    return max(8, min(500, math.ceil(n_cases / 64)))


@dataclass
class RunSummary:
    out: Path
    n_cases: int
    n_chunks: int
    skipped_chunks: int
    counts: dict
    seconds: float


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


def recording_id_for(study) -> str:
    """Stable across resumes: derived from the study's name and text."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"iostv-hf:{study.name}:{_study_hash(study)}"))


def _run_chunk(index: int, cases: pd.DataFrame, baselines: dict, rec_path: str | None,
               recording_id: str) -> tuple[int, pd.DataFrame]:
    """Worker entry point: solve one chunk (and write its recording)."""
    recording = (rec_path, recording_id) if rec_path else None
    return index, solve_chunk(cases, baselines, recording)


def _failed_rows(cases: pd.DataFrame, message: str, baselines: dict) -> pd.DataFrame:
    rows = cases.copy()
    rows["status"] = "failed"
    rows["message"] = message
    return conform(rows, cases.columns, baselines)


class _Progress:
    """A live bar on a terminal (tqdm), plain periodic lines otherwise."""

    def __init__(self, total: int, done: int, stream=None, every: float = 5.0):
        self.stream = stream or sys.stderr
        self.total, self.done, self.failures = total, done, 0
        self.t0 = time.monotonic()
        self.start_done = done
        self.every, self.last = every, 0.0
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm  # only for a terminal


            self.bar = tqdm(total=total, initial=done, unit="case", file=self.stream,
                            dynamic_ncols=True, smoothing=0.1)

    def update(self, n: int, failures: int) -> None:
        self.done += n
        self.failures += failures
        if self.bar is not None:
            self.bar.set_postfix(failures=self.failures, refresh=False)
            self.bar.update(n)
            return
        now = time.monotonic()
        if now - self.last >= self.every or self.done == self.total:
            self.last = now
            rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            print(f"{self.done}/{self.total} cases, {rate:.1f} cases/s, ETA {eta:.0f} s, "
                  f"{self.failures} failures", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Backend:
    """Creates executors and recognizes worker death, for one backend."""

    def __init__(self, name: str, workers: int, scheduler: str | None):
        self.name, self.workers, self.scheduler = name, workers, scheduler
        self.client = None
        self.cluster = None

    def connect(self) -> None:
        """Start or reach the dask cluster (nothing for the process pool); RunError on failure."""
        if self.name != "dask" or self.client is not None:
            return
        from dask.distributed import Client, LocalCluster  # heavy, and only for --backend dask


        try:
            if self.scheduler:
                self.client = Client(self.scheduler, timeout=20)
            else:
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            processes=True, dashboard_address=None)
                self.client = Client(self.cluster)
        except (OSError, TimeoutError) as err:
            where = self.scheduler or "a LocalCluster"
            raise RunError(f"--backend dask: cannot reach {where}: {one_line(err)}") from None

    def executor(self, workers: int | None = None) -> Executor:
        if self.name == "process":
            return ProcessPoolExecutor(max_workers=workers or self.workers,
                                       mp_context=mp.get_context("fork"))
        self.connect()
        return self.client.get_executor()

    @staticmethod
    def worker_died(err: BaseException) -> bool:
        if isinstance(err, BrokenProcessPool):
            return True
        return type(err).__name__ == "KilledWorker"

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def run_study(study, out=None, *, workers: int | None = None, backend: str = "process",
              scheduler: str | None = None, resume: bool = False, recordings: bool = True,
              progress_stream=None) -> RunSummary:
    """Solve every case of ``study`` and write shards, recordings and the manifest.

    Raises :class:`RunError` when the output directory holds another run (without ``resume``)
    or a different study (with ``resume``).
    """
    t0 = time.monotonic()
    started = datetime.now(UTC).isoformat()
    out = output_dir(study, out)
    shards_dir, rec_dir = out / SHARDS, out / RECORDINGS
    cases = study.cases()
    N = len(cases)
    size = 1 if study.design is not None else chunk_size_for(N)  # a design takes seconds
    n_chunks = math.ceil(N / size)
    manifest_path = out / MANIFEST
    study_hash = _study_hash(study)
    if manifest_path.exists() or (shards_dir.exists() and any(shards_dir.glob("*.parquet"))):
        if not resume:
            raise RunError(f"{out} already holds a run: use --resume to continue it, or --out "
                           "for a new directory (or delete it)")
        old = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
        if old.get("study_sha256") not in (None, study_hash):
            raise RunError(f"{out} holds a run of a different study file (sha256 "
                           f"{old['study_sha256'][:12]}): resume needs the same file")
        history = {"started": old.get("started", started),
                   "resumed": [*old.get("resumed", []), started]}
    else:
        history = {"started": started}
    workers = workers or os.cpu_count() or 1
    be = _Backend(backend, workers, scheduler)
    be.connect()  # an unreachable scheduler fails before anything is written
    shards_dir.mkdir(parents=True, exist_ok=True)
    if recordings:
        rec_dir.mkdir(parents=True, exist_ok=True)
    manifest = {
        "study": study.name, "kind": study.kind, "description": study.description,
        "study_file": str(study.source_path) if study.source_path else None,
        "study_sha256": study_hash, "study_text": study.source_text,
        "versions": _versions(), "git_commit": _git_commit(),
        **history, "finished": None, "status": "running",
        "backend": backend, "workers": workers, "scheduler": scheduler, "recordings": recordings,
        "recording_id": recording_id_for(study), "application_id": "iostv-hf",
        "n_cases": N, "chunk_size": size, "n_chunks": n_chunks, "counts": {},
    }
    write_manifest(out, manifest)

    def shard(i):
        return shard_path(out, i)

    # the shard is written after the worker closed the chunk's recording: it marks completion
    todo = [i for i in range(n_chunks) if not shard(i).exists()]
    skipped = n_chunks - len(todo)
    chunks = {i: cases.iloc[i * size:(i + 1) * size] for i in todo}
    done_cases = sum(min(size, N - i * size) for i in range(n_chunks) if i not in chunks)
    manifest["workers"] = workers
    print(f"{study.name}: {N} cases in {n_chunks} chunks of {size}"
          + (f", {skipped} chunks already complete" if skipped else "")
          + f"; {workers} workers ({backend})", file=progress_stream or sys.stderr, flush=True)
    prog = _Progress(N, done_cases, progress_stream)
    rid = manifest["recording_id"]

    job = _Job(study.baselines, rec_dir if recordings else None, rid)

    def finish(i, rows):
        write_shard(shard(i), rows)
        bad = int((~rows["status"].isin(["exact", "converged"])).sum())
        prog.update(len(chunks[i]), bad)  # a design study's chunk has more rows than cases

    try:
        attempts = dict.fromkeys(chunks, 0)
        remaining = chunks
        while remaining:
            died = _run_pool(be, remaining, job, finish)
            for i in died:
                attempts[i] += 1
            for i in died:  # repeatedly caught in a dying pool: alone on a fresh worker, bisect
                if attempts[i] >= ATTEMPTS:
                    finish(i, _isolate(be, i, chunks[i], job))
            remaining = {i: chunks[i] for i in died if attempts[i] < ATTEMPTS}
    except BaseException as err:  # Ctrl-C, or an I/O error: say so, keep the complete shards
        status = "interrupted" if isinstance(err, KeyboardInterrupt) else f"failed: {one_line(err)}"
        manifest.update(status=status, finished=datetime.now(UTC).isoformat())
        write_manifest(out, manifest)
        raise
    finally:
        prog.close()
        be.close()
    table = pd.read_parquet(shards_dir, columns=["status"])
    counts = table["status"].value_counts().to_dict()
    manifest.update(status="complete", finished=datetime.now(UTC).isoformat(),
                    counts={k: int(v) for k, v in counts.items()},
                    seconds=round(time.monotonic() - t0, 3))
    write_manifest(out, manifest)
    return RunSummary(out, N, n_chunks, skipped, manifest["counts"], time.monotonic() - t0)


class _Job:
    """How chunks are submitted, and the rows of a chunk that could not be solved."""

    def __init__(self, baselines: dict, rec_dir: Path | None, recording_id: str):
        self.baselines, self.rec_dir, self.recording_id = baselines, rec_dir, recording_id

    def submit(self, ex: Executor, i: int, frame: pd.DataFrame, part: int | None = None):
        path = None
        if self.rec_dir is not None:
            path = str(recording_path(self.rec_dir.parent, i, part))
        return ex.submit(_run_chunk, i, frame, self.baselines, path, self.recording_id)

    def fail(self, frame: pd.DataFrame, message: str) -> pd.DataFrame:
        return _failed_rows(frame, message, self.baselines)


def _run_pool(be: _Backend, chunks: dict, job: _Job, finish) -> list[int]:
    """Run chunks on one executor; returns those whose worker died (a broken pool fails all)."""
    died: list[int] = []
    ex = be.executor()
    try:
        pending = {job.submit(ex, i, frame): i for i, frame in chunks.items()}
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                i = pending.pop(fut)
                err = fut.exception()
                if err is None:
                    finish(*fut.result())
                elif be.worker_died(err):
                    died.append(i)
                else:
                    finish(i, job.fail(chunks[i], one_line(err)))
    finally:
        if be.name == "process":
            ex.shutdown(wait=False, cancel_futures=True)
    return sorted(died)


def _isolate(be: _Backend, i: int, frame: pd.DataFrame, job: _Job) -> pd.DataFrame:
    """Retry a chunk alone on a fresh worker; bisect it down to the case that kills workers."""
    for _ in range(ATTEMPTS):
        ok, rows = _try_alone(be, i, frame, job)
        if ok:
            return rows
    if len(frame) == 1:
        return job.fail(frame, f"worker died {ATTEMPTS} times solving this case "
                               "(killed or out of memory)")
    half = len(frame) // 2
    return pd.concat([_isolate(be, i, frame.iloc[:half], job),
                      _isolate(be, i, frame.iloc[half:], job)], ignore_index=True)


def _try_alone(be: _Backend, i, frame, job: _Job):
    ex = be.executor(workers=1) if be.name == "process" else be.executor()
    try:
        fut = job.submit(ex, i, frame, part=int(frame.index[0]))
        try:
            return True, fut.result()[1]
        except Exception as err:
            if be.worker_died(err):
                return False, None
            return True, job.fail(frame, one_line(err))
    finally:
        if be.name == "process":
            ex.shutdown(wait=True, cancel_futures=True)
