"""Where chunks run: a process pool (default) or dask.distributed, through one loop.

Both are :class:`concurrent.futures.Executor` s.  At most one chunk per worker is in flight, so
when a worker dies (OOM, a signal) only the chunks that were running are suspects: they are
retried (:data:`ATTEMPTS` times), then run alone on a fresh worker and bisected down to the case
that kills it, which becomes a row with status ``"failed"`` (a piece is split at its first death
alone, one case is ``failed`` after :data:`ATTEMPTS`).  A chunk that raises (an I/O error:
the chunk solver itself turns every case failure into a row) is left without rows, to be redone
by ``--resume``.  Process workers ignore Ctrl-C (the driver handles it) and die with the driver.

On dask no wait is unbounded: the cluster is watched while chunks are in flight.  A
LocalCluster's suspect pieces are bisected in forked processes of this machine, as on the process
backend (each death of a dask worker costs a restart of seconds).  The driver is
the retry policy (the LocalCluster's scheduler gives up on a task at its first worker death:
``allowed-failures = 0``), a LocalCluster short of workers is topped up (dask's nanny never
restarts a worker killed during its own start-up, and the cluster dropped a worker gone 15 s:
runs with a killer case hung on an empty cluster), and a cluster without any worker for
:data:`NO_WORKERS_TIMEOUT` ends the run (:class:`pipeline.errors.RunFailed`, resumable).
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import logging
import math
import multiprocessing as mp
import os
import signal
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

import pandas as pd

from ..errors import RunError, RunFailed, one_line

__all__ = ["ATTEMPTS", "NO_WORKERS_TIMEOUT", "Backend", "run_chunks"]

#: Runs of a suspect chunk before it is bisected.
ATTEMPTS = 2
#: Seconds a dask cluster may have no worker at all while chunks wait: then the run ends
#: (``PIPELINE_NO_WORKERS_TIMEOUT``, a positive number of seconds, sets another).
NO_WORKERS_TIMEOUT = 60.0
#: Seconds to reach a given dask scheduler before the run ends in one line
#: (``PIPELINE_DASK_CONNECT_TIMEOUT`` sets another).
CONNECT_TIMEOUT = 20.0
#: Seconds a LocalCluster may be short of workers before it gets fresh ones.
HEAL_AFTER = 30.0
#: Seconds between looks at a dask cluster while nothing completes.
_POLL = 0.5
_PR_SET_PDEATHSIG = 1


class _ChunkFailed(Exception):
    """A chunk raised instead of returning rows (its message is the first line)."""


def _worker_init(driver: int | None) -> None:
    """In each process worker: Ctrl-C is the driver's to handle, SIGTERM ends the worker, and
    the kernel kills the worker when its parent dies (Linux ``PR_SET_PDEATHSIG``): the driver,
    or (``driver`` None) the forkserver, which ends with the driver.  What the worker inherits
    is frozen out of its garbage collector (``gc.freeze``, O(1)): a full collection would
    otherwise walk the driver's ~200,000 objects (~0.1 s each time, and every page it touches
    copied from the parent)."""
    gc.freeze()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: workers end when their pipe closes
        pass
    orphan = os.getppid() == 1 if driver is None else os.getppid() != driver
    if orphan:  # the parent died before the signal was armed
        os._exit(1)


def _forkserver():
    """The forkserver start method, the chunk solver preloaded: workers forked in milliseconds
    from a clean single-threaded process (a dask driver has the cluster's threads)."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["pipeline.run.cases"])
    return ctx


def _seconds(variable: str, default: float) -> float:
    """The environment ``variable`` where it is a positive finite number of seconds, else
    ``default``."""
    try:
        value = float(os.environ.get(variable, default))
    except ValueError:
        return default
    return value if math.isfinite(value) and value > 0 else default


def no_workers_timeout() -> float:
    """:data:`NO_WORKERS_TIMEOUT`, or ``PIPELINE_NO_WORKERS_TIMEOUT``."""
    return _seconds("PIPELINE_NO_WORKERS_TIMEOUT", NO_WORKERS_TIMEOUT)


class Backend:
    """Creates executors and recognizes worker death, for one backend ("process" or "dask")."""

    def __init__(self, name: str, workers: int, scheduler: str | None):
        self.name, self.workers, self.scheduler = name, workers, scheduler
        self.client = None
        self.cluster = None
        self._config = None  # the dask settings of our LocalCluster, undone by close()
        self._short_since: float | None = None  # since when the dask cluster lacks workers
        self._empty_since: float | None = None  # since when it has none

    def connect(self) -> None:
        """Start or reach the dask cluster (nothing for the process pool); RunError on failure."""
        if self.name != "dask" or self.client is not None:
            return
        import dask  # heavy, and only for --backend dask
        from dask.distributed import Client, LocalCluster

        try:
            if self.scheduler:
                self.client = Client(self.scheduler,
                                     timeout=_seconds("PIPELINE_DASK_CONNECT_TIMEOUT",
                                                      CONNECT_TIMEOUT))
            else:
                # The runner retries and bisects chunks itself, so the scheduler gives up on a
                # task at its first worker death (dask's default, 3 retries, cost 4 deaths each
                # and sent innocent tasks queued on the same worker down with it); worker
                # deaths are reported as rows and progress lines, so dask's own logs of them
                # (multi-line, on every restart) are silenced.
                # A LocalCluster closes a worker that has not come back within 15 s (lost-worker
                # timeout, read when a worker is lost): under load that killed restarting
                # workers with a task just sent to them; here only watch() adds workers.  Both
                # settings hold until close().
                self._config = dask.config.set({"distributed.scheduler.allowed-failures": 0,
                                                "distributed.deploy.lost-worker-timeout": "1 day"})
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            processes=True, dashboard_address=None,
                                            silence_logs=logging.CRITICAL)
                self.client = Client(self.cluster)
        except (OSError, TimeoutError, ValueError, TypeError) as err:
            self.close()
            where = self.scheduler or "a LocalCluster"
            raise RunError(f"--backend dask: cannot reach {where}: {one_line(err)}") from None

    def _live_threads(self) -> int:
        """Threads of the dask workers connected now (asked of the scheduler, not cached)."""
        try:
            return sum(self.client.nthreads().values())
        except (OSError, TimeoutError, RuntimeError):  # the scheduler is unreachable
            return 0

    def watch(self) -> None:
        """Look at the dask cluster while chunks wait: top up a LocalCluster short of workers
        for :data:`HEAL_AFTER`; RunFailed when no worker has been there for
        :data:`NO_WORKERS_TIMEOUT` (nothing in flight could ever finish)."""
        if self.name != "dask":
            return
        now = time.monotonic()
        live = self._live_threads()
        self._empty_since = None if live else (self._empty_since or now)
        limit = no_workers_timeout()
        if self._empty_since is not None and now - self._empty_since > limit:
            where = self.scheduler or "the LocalCluster"
            raise RunFailed(f"--backend dask: {where} has had no worker for {limit:g} s; the "
                            "chunks done are kept: run again with --resume")
        if self.cluster is None:
            return
        self._short_since = None if live >= self.workers else (self._short_since or now)
        if self._short_since is not None and now - self._short_since > HEAL_AFTER:
            # Fresh workers for those that did not come back (a restart takes 1-5 s).  None is
            # removed: closing a worker that is still starting kills the task it just got.
            self.cluster.scale(len(self.cluster.worker_spec) + self.workers - live)
            self._short_since = now

    def progressed(self) -> None:
        """A chunk finished (or died): the cluster had a worker just now."""
        self._empty_since = None

    def executor(self, workers: int | None = None) -> Executor:
        if self.name == "process":
            return ProcessPoolExecutor(max_workers=workers or self.workers,
                                       mp_context=mp.get_context("fork"),
                                       initializer=_worker_init, initargs=(os.getpid(),))
        self.connect()
        return self.client.get_executor(pure=False)  # a resubmitted chunk is a new task

    def isolated(self) -> Executor:
        """A fresh single worker for a suspect piece, alone.  A LocalCluster's pieces run in a
        process of this machine forked by a forkserver (a dask worker restarts in 1-10 s after
        each death, a fork takes milliseconds); a remote cluster's run on the cluster."""
        if self.name == "process":
            return self.executor(workers=1)
        if self.cluster is not None:
            return ProcessPoolExecutor(max_workers=1, mp_context=_forkserver(),
                                       initializer=_worker_init, initargs=(None,))
        return self.executor()

    def slots(self) -> int:
        """Chunks in flight at once: one per worker (a LocalCluster's, as asked for)."""
        if self.client is not None:
            live = self._live_threads()
            return max(1, min(live, self.workers) if self.cluster is not None else live)
        return self.workers

    @staticmethod
    def worker_died(err: BaseException) -> bool:
        return isinstance(err, BrokenProcessPool) or type(err).__name__ == "KilledWorker"

    def shutdown(self, ex: Executor, kill: bool = False) -> None:
        """Release an executor; ``kill`` ends its process workers at once (on an interrupt)."""
        if not isinstance(ex, ProcessPoolExecutor):
            return
        if kill:
            for p in list((getattr(ex, "_processes", None) or {}).values()):
                p.terminate()
        ex.shutdown(wait=not kill, cancel_futures=True)

    def close(self) -> None:
        """Disconnect from dask and stop a LocalCluster, within bounded time (a nanny that
        lost its worker can hang a plain close)."""
        with contextlib.suppress(OSError, TimeoutError, RuntimeError):
            if self.client is not None:
                self.client.close(timeout=10)
            if self.cluster is not None:
                self.cluster.close(timeout=10)
        if self._config is not None:
            self._config.__exit__(None, None, None)
        self.client = self.cluster = self._config = None


#: ``submit(executor, chunk index, cases, part) -> Future`` of ``(index, rows)``; ``rows`` is
#: whatever ``finish`` takes (a whole chunk's worker may have written them itself), and a piece
#: (``part`` not None) returns the rows themselves, to be joined.
Submit = Callable[[Executor, int, pd.DataFrame, "int | None"], object]


def run_chunks(be: Backend, chunks: dict[int, pd.DataFrame], submit: Submit,
               finish: Callable[[int, pd.DataFrame], None],
               fail: Callable[[pd.DataFrame, str], pd.DataFrame]) -> dict[int, str]:
    """Run every chunk, calling ``finish(i, rows)`` as each completes.

    ``fail(cases, message)`` makes the rows of cases that kill every worker they run on.
    Returns ``{chunk: message}`` for the chunks that raised (they have no rows).
    """
    attempts = dict.fromkeys(chunks, 0)
    errors: dict[int, str] = {}
    queue = list(chunks)
    while queue:
        died, unsent = _run_pool(be, queue, chunks, submit, finish, errors)
        for i in died:
            attempts[i] += 1
            if attempts[i] >= ATTEMPTS:  # repeatedly caught in a dying pool: alone, bisected
                try:
                    finish(i, _isolate(be, i, chunks[i], submit, fail))
                except _ChunkFailed as err:
                    errors[i] = str(err)
        queue = [i for i in died if attempts[i] < ATTEMPTS] + unsent
    return errors


def _run_pool(be, queue, chunks, submit, finish, errors):
    """Run chunks on one executor, one per worker; ``(died, not submitted)`` when a process pool
    breaks (every chunk in flight then is a suspect), ``(died, [])`` at the end."""
    died: list[int] = []
    queue = list(queue)
    ex = be.executor()
    pending: dict = {}
    broken = False
    slots = be.slots()
    try:
        while pending or (queue and not broken):
            while queue and not broken and len(pending) < slots:
                try:
                    pending[submit(ex, queue[0], chunks[queue[0]], None)] = queue[0]
                except BrokenProcessPool:  # a worker died since the last completion
                    broken = True
                    break
                queue.pop(0)
            if not pending:
                break
            for fut in _wait(be, pending):
                i = pending.pop(fut)
                err = fut.exception()
                if err is None:
                    finish(*fut.result())
                elif be.worker_died(err):
                    died.append(i)
                    broken = broken or be.name == "process"
                else:
                    errors[i] = f"chunk {i}: {one_line(err)}"
    except BaseException:
        be.shutdown(ex, kill=True)
        raise
    be.shutdown(ex)
    return sorted(died), queue


def _wait(be, pending) -> set:
    """The futures done first; on dask the cluster is watched meanwhile (never unbounded)."""
    timeout = _POLL if be.name == "dask" else None
    while True:
        done, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
        if done:
            be.progressed()
            return done
        be.watch()


def _isolate(be, i, frame, submit, fail) -> pd.DataFrame:
    """Run a chunk alone on a fresh worker; bisect it down to the case that kills workers."""
    return _bisect(be, i, frame, submit, fail, guilty=False)[0]


def _bisect(be, i, frame, submit, fail, guilty: bool) -> tuple[pd.DataFrame, bool]:
    """``(rows, clean)``: a piece's rows, and whether no case of it killed its worker.

    A piece of several cases is split at its first death (a death that was not its fault only
    costs a split), and a ``guilty`` one (its parent died alone, its first half did not) is
    split without a run of its own; a single case is ``failed`` only after :data:`ATTEMPTS`
    deaths.  Every death on dask is a worker restart (seconds): this saves half of them.
    """
    if len(frame) == 1 or not guilty:
        for _ in range(ATTEMPTS if len(frame) == 1 else 1):
            rows = _alone(be, i, frame, submit)
            if rows is not None:
                return rows, True
    if len(frame) == 1:
        return fail(frame, f"worker died {ATTEMPTS} times solving this case "
                           "(killed or out of memory)"), False
    half = len(frame) // 2
    first, clean = _bisect(be, i, frame.iloc[:half], submit, fail, guilty=False)
    second, _ = _bisect(be, i, frame.iloc[half:], submit, fail, guilty=clean)
    return pd.concat([first, second], ignore_index=True), False


def _alone(be, i, frame, submit) -> pd.DataFrame | None:
    """The rows of one run on a fresh single worker; None if the worker died."""
    ex = be.isolated()
    try:
        fut = submit(ex, i, frame, int(frame.index[0]))
        if not isinstance(ex, ProcessPoolExecutor):  # a process pool breaks when it dies
            _wait(be, {fut})
        try:
            return fut.result()[1]
        except Exception as err:
            if be.worker_died(err):
                return None
            raise _ChunkFailed(f"chunk {i}: {one_line(err)}") from None
    except BaseException:
        be.shutdown(ex, kill=True)
        raise
    finally:
        be.shutdown(ex)
