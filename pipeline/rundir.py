"""The run directory ``data/<name>/``: its names, atomic writes, the manifest and the results.

Layout::

    manifest.json                          provenance, chunking, counts by status
    results.parquet/chunk-00000.parquet    one shard per chunk
    recordings/chunk-00000.rrd             one Rerun file per chunk
    views/subset-<hash>.rrd                cases extracted for the viewer

Every file is written under a hidden temporary name in its directory and renamed into place
when complete, so a reader sees either the old file, the whole new one, or none.
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Callable
from pathlib import Path

import pandas as pd

__all__ = ["SHARDS", "RECORDINGS", "MANIFEST", "VIEWS", "output_dir", "shard_path",
           "recording_path", "temporary", "atomic_write", "atomic_write_with", "write_shard",
           "read_manifest", "write_manifest", "read_results"]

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
    finally:
        tmp.unlink(missing_ok=True)
    return path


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
