"""The run directory ``data/<name>/``: its names, atomic writes, the manifest and the results.

Layout::

    manifest.json                          provenance, chunking, counts by status
    results.parquet/chunk-00000.parquet    one shard per chunk
    recordings/chunk-00000.rrd             one Rerun file per chunk
    views/subset-<hash>.rrd                cases extracted for the viewer
    .lock                                  held by the run that is using the directory

Every file is written under a hidden temporary name in its directory and renamed into place
when complete, so a reader sees either the old file, the whole new one, or none.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from .errors import RunError

__all__ = ["SHARDS", "RECORDINGS", "MANIFEST", "VIEWS", "output_dir", "shard_path",
           "recording_path", "temporary", "atomic_write", "atomic_write_with", "write_shard",
           "read_manifest", "write_manifest", "read_results", "LOCK", "RunLock", "shard_is_whole",
           "shard_problem", "run_problems", "describe_problems", "remove_leftovers"]

SHARDS = "results.parquet"
RECORDINGS = "recordings"
MANIFEST = "manifest.json"
VIEWS = "views"


def output_dir(study, out: str | os.PathLike | None = None) -> Path:
    """``out``, else ``data/<study name>``."""
    return Path(out) if out is not None else Path("data") / study.name


def shard_path(out: Path, chunk: int) -> Path:
    return Path(out) / SHARDS / f"chunk-{chunk:05d}.parquet"


def recording_path(out: Path, chunk: int, part: int | None = None) -> Path:
    """A chunk's recording; ``part`` names a piece of a chunk that is being bisected."""
    name = f"chunk-{chunk:05d}" + ("" if part is None else f".part-{part:05d}")
    return Path(out) / RECORDINGS / f"{name}.rrd"


def temporary(path: Path) -> Path:
    """A hidden temporary name next to ``path``, unique to this process and call."""
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_with(path: str | os.PathLike, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` to fill a temporary file, then rename it to ``path``.

    The temporary file is removed if ``write`` raises (or the process is interrupted there).
    """
    path = Path(path)
    tmp = temporary(path)
    try:
        write(tmp)
        _fsync(tmp)
        os.replace(tmp, path)
    except OSError as err:  # a full disk, a quota, a read-only directory: name the file
        raise _named(err, path) from None
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _named(err: OSError, path: Path) -> OSError:
    """``err`` as ``OSError(errno, "cannot write <path>: <strerror>")``: the file and the
    operating system's reason on one line (pyarrow's own message names neither)."""
    if (err.strerror or str(err)).startswith("cannot write "):  # named already
        return err
    code = err.errno
    reason = os.strerror(code) if code else (str(err).splitlines() or ["write failed"])[0]
    return OSError(code, f"cannot write {path}: {reason}")


def atomic_write(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write_with(path, lambda tmp: tmp.write_bytes(data))


def write_shard(path: Path, rows: pd.DataFrame) -> Path:
    """One results shard (parquet, no index), atomically."""
    return atomic_write_with(path, lambda tmp: rows.to_parquet(tmp, index=False))


def read_manifest(out: str | os.PathLike) -> dict | None:
    """The run's manifest (None when there is none); ``ValueError`` when it is not JSON."""
    path = Path(out) / MANIFEST
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def write_manifest(out: str | os.PathLike, manifest: dict) -> Path:
    return atomic_write(Path(out) / MANIFEST, json.dumps(manifest, indent=2).encode())


def read_results(out: str | os.PathLike, columns=None) -> pd.DataFrame:
    """The whole results table of a run directory, in case order."""
    return pd.read_parquet(Path(out) / SHARDS, columns=columns).reset_index(drop=True)


LOCK = ".lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def _owner(fd: int, wait: float = 2.0) -> str:
    """The pid of the run holding the lock: the one the file names once it is alive (the
    holder writes it just after taking the lock, over a finished run's pid)."""
    deadline = time.monotonic() + wait
    while True:
        text = os.pread(fd, 32, 0).decode(errors="replace")
        first = text.split("\n", 1)[0].strip()
        if first.isdigit() and "\n" in text and _alive(int(first)):
            return first
        if time.monotonic() > deadline:
            return first or "?"
        time.sleep(0.01)


class RunLock:
    """An exclusive lock on a run directory, held for the life of one run.

    ``flock`` on ``<out>/.lock``: the kernel releases it when the process ends, however it ends
    (no stale locks); the file holds the owner's pid for the message a second run gets.
    """

    def __init__(self, out: str | os.PathLike):
        self.out = Path(out)
        self.path = self.out / LOCK
        self.fd: int | None = None

    def acquire(self) -> RunLock:
        self.out.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _owner(fd)
            os.close(fd)
            raise RunError(f"{self.out} is in use by another run (pid {owner}): wait for it to "
                           "end, or use --data for another directory") from None
        pid = f"{os.getpid()}\n".encode()
        os.pwrite(fd, pid, 0)  # the new pid over the old one, then the rest cut: never empty
        os.ftruncate(fd, len(pid))
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # the file stays: removing it would race with a new run's open
            self.fd = None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def shard_problem(path: Path, columns=None) -> str | None:
    """Why a shard does not count as complete, in a few words (None when it does): missing,
    unreadable (its parquet footer does not read back), empty, or with other columns than
    ``columns`` (the manifest's; not checked when None)."""
    import pyarrow.parquet as pq  # only when resuming or reporting: `--help` stays fast

    if not path.is_file():
        return "missing"
    try:
        meta = pq.read_metadata(path)
        names = meta.schema.to_arrow_schema().names
    except Exception:  # pyarrow raises several types for a truncated or foreign file
        return "unreadable"
    if meta.num_rows == 0:
        return "empty"
    if columns is not None and names != list(columns):
        lacks = [c for c in columns if c not in names]
        extra = [c for c in names if c not in columns]
        if lacks:
            return f"lacks column{'s' * (len(lacks) > 1)} {', '.join(lacks[:3])}" + (
                ", ..." if len(lacks) > 3 else "")
        if extra:
            return f"has other column{'s' * (len(extra) > 1)} {', '.join(extra[:3])}" + (
                ", ..." if len(extra) > 3 else "")
        return "has its columns in another order"
    return None


def shard_is_whole(path: Path, columns=None) -> bool:
    """A shard counts as complete only if its parquet footer reads back with rows (and, given
    ``columns``, exactly those columns)."""
    return shard_problem(path, columns) is None


def run_problems(out: str | os.PathLike, manifest: dict) -> dict[str, str]:
    """Every chunk of the manifest checked (present, readable, its columns the manifest's):
    ``{shard name: problem}`` of those that are not, and of shards the manifest has no chunk
    for.  Empty for a manifest without ``n_chunks`` (nothing to check against)."""
    n = manifest.get("n_chunks")
    if not isinstance(n, int) or n < 0:
        return {}
    columns = manifest.get("columns") if isinstance(manifest.get("columns"), list) else None
    out = Path(out)
    problems = {}
    for i in range(n):
        path = shard_path(out, i)
        problem = shard_problem(path, columns)
        if problem is not None:
            problems[path.stem] = problem
    for path in sorted((out / SHARDS).glob("chunk-*.parquet")):
        if not path.stem[6:].isdigit() or int(path.stem[6:]) >= n:
            problems[path.stem] = "not a chunk of the manifest"
    return problems


def describe_problems(out: str | os.PathLike, problems: dict[str, str], n_chunks: int) -> str:
    """One line: how many of the run's chunks are missing or damaged, which, and what to do."""
    names = list(problems)
    if all(p == "missing" for p in problems.values()):
        what, items = "missing", names
    else:
        what = "missing or damaged"
        items = [f"{name} {problem}" for name, problem in problems.items()]
    shown = ", ".join(items[:5]) + (", ..." if len(items) > 5 else "")
    return (f"{out}: {len(names)} of {n_chunks} chunks {what} ({shown}): run again with "
            "--resume")


def remove_leftovers(out: str | os.PathLike, complete: set[int]) -> int:
    """Delete temporary files and the recordings of chunks without a complete shard (a run that
    was killed left them); returns how many files went.  Call with the run's lock held."""
    out = Path(out)
    gone = 0
    for d in (out, out / SHARDS, out / RECORDINGS):
        if not d.is_dir():
            continue
        for f in d.iterdir():
            stale = f.name.startswith(".") and f.name.endswith(".tmp")
            if d.name == RECORDINGS and f.name.startswith("chunk-") and f.suffix == ".rrd":
                stale = stale or int(f.name[6:11]) not in complete
            if stale and f.is_file():
                f.unlink(missing_ok=True)
                gone += 1
    return gone
