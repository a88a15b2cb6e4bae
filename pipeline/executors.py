"""Where chunks run: a process pool (default) or dask.distributed, through one loop.

Both are :class:`concurrent.futures.Executor` s.  At most one chunk per worker is in flight, so
when a worker dies (OOM, a signal) only the chunks that were running are suspects: they are
retried (:data:`ATTEMPTS` times), then run alone on a fresh worker and bisected down to the case
that kills it, which becomes a row with status ``"failed"``.  A chunk that raises (an I/O error:
the chunk solver itself turns every case failure into a row) is left without rows, to be redone
by ``--resume``.  Process workers ignore Ctrl-C (the driver handles it) and die with the driver.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import signal
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

import pandas as pd

from .errors import RunError, one_line

__all__ = ["ATTEMPTS", "Backend", "run_chunks"]

#: Runs of a suspect chunk before it is bisected.
ATTEMPTS = 2
_PR_SET_PDEATHSIG = 1


class _ChunkFailed(Exception):
    """A chunk raised instead of returning rows (its message is the first line)."""


def _worker_init(driver: int) -> None:
    """In each process worker: Ctrl-C is the driver's to handle, SIGTERM ends the worker, and
    the kernel kills the worker when the driver dies (Linux ``PR_SET_PDEATHSIG``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: workers end when their pipe closes
        pass
    if os.getppid() != driver:  # the driver died before the signal was armed
        os._exit(1)


class Backend:
    """Creates executors and recognizes worker death, for one backend ("process" or "dask")."""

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
        except (OSError, TimeoutError, ValueError, TypeError) as err:
            where = self.scheduler or "a LocalCluster"
            raise RunError(f"--backend dask: cannot reach {where}: {one_line(err)}") from None

    def executor(self, workers: int | None = None) -> Executor:
        if self.name == "process":
            return ProcessPoolExecutor(max_workers=workers or self.workers,
                                       mp_context=mp.get_context("fork"),
                                       initializer=_worker_init, initargs=(os.getpid(),))
        self.connect()
        return self.client.get_executor()

    def slots(self) -> int:
        """Chunks in flight at once: one per worker."""
        if self.client is not None:
            return max(1, sum(w.get("nthreads", 1) for w in
                              self.client.scheduler_info().get("workers", {}).values()))
        return self.workers

    @staticmethod
    def worker_died(err: BaseException) -> bool:
        return isinstance(err, BrokenProcessPool) or type(err).__name__ == "KilledWorker"

    def shutdown(self, ex: Executor, kill: bool = False) -> None:
        """Release an executor; ``kill`` ends its process workers at once (on an interrupt)."""
        if self.name != "process":
            return
        if kill:
            for p in list((getattr(ex, "_processes", None) or {}).values()):
                p.terminate()
        ex.shutdown(wait=not kill, cancel_futures=True)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()


#: ``submit(executor, chunk index, cases, part) -> Future`` of ``(index, rows)``.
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
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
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


def _isolate(be, i, frame, submit, fail) -> pd.DataFrame:
    """Run a chunk alone on a fresh worker; bisect it down to the case that kills workers."""
    for _ in range(ATTEMPTS):
        rows = _alone(be, i, frame, submit)
        if rows is not None:
            return rows
    if len(frame) == 1:
        return fail(frame, f"worker died {ATTEMPTS} times solving this case "
                           "(killed or out of memory)")
    half = len(frame) // 2
    return pd.concat([_isolate(be, i, frame.iloc[:half], submit, fail),
                      _isolate(be, i, frame.iloc[half:], submit, fail)], ignore_index=True)


def _alone(be, i, frame, submit) -> pd.DataFrame | None:
    """The rows of one run on a fresh single worker; None if the worker died."""
    ex = be.executor(workers=1) if be.name == "process" else be.executor()
    try:
        fut = submit(ex, i, frame, int(frame.index[0]))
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
