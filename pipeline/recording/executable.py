"""The ``rerun`` executable installed with rerun-sdk, and its file tools: rrd verify, rrd merge."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from ..errors import RecordingError
from ..rundir import atomic_write_with
from .read import Paths, rrd_files

__all__ = ["rerun_cli", "verify", "merge_recordings"]


def rerun_cli() -> str:
    """Path of the ``rerun`` executable installed with rerun-sdk.

    Prefers the one next to ``sys.executable`` (same environment as the SDK), then ``PATH``.

    Returns
    -------
    str

    Raises
    ------
    RecordingError
        If no ``rerun`` executable is found.
    """
    here = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if here.is_file() and os.access(here, os.X_OK):
        return str(here)
    found = shutil.which("rerun")
    if found is None:
        raise RecordingError("the `rerun` executable (installed with rerun-sdk) was not found")
    return found


def _rrd(*args: str) -> subprocess.CompletedProcess[str]:
    """Run ``rerun rrd ARGS`` and capture its output."""
    env = dict(os.environ)
    env.setdefault("CI", "1")  # no first-run analytics notice
    return subprocess.run([rerun_cli(), "rrd", *args], capture_output=True, text=True, env=env,
                          check=False)


def verify(paths: Paths) -> None:
    """Check files with ``rerun rrd verify`` (loadable, footers present and well formed).

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.

    Raises
    ------
    RecordingError
        If a file is missing or ``rerun rrd verify`` rejects it (its message is included).
    """
    files = rrd_files(paths)
    if not files:
        return
    proc = _rrd("verify", *map(str, files))
    if proc.returncode != 0:
        message = " ".join((proc.stderr or proc.stdout).split())
        names = ", ".join(map(str, files))
        raise RecordingError(
            f"rerun rrd verify failed (exit {proc.returncode}) for {names}: {message[-2000:]}"
        )


def merge_recordings(paths: Sequence[str | os.PathLike[str]], out_path: str | os.PathLike[str]) -> Path:
    """Merge files into one with ``rerun rrd merge``, atomically.

    Parameters
    ----------
    paths : sequence of paths
        ``.rrd`` files (chunks of one run: same application and recording id).
    out_path : str or os.PathLike
        Output ``.rrd`` file.

    Returns
    -------
    pathlib.Path
        ``out_path``.

    Raises
    ------
    RecordingError
        If ``rerun rrd merge`` fails.
    """
    files = rrd_files(paths)

    def merge(tmp: Path) -> None:
        proc = _rrd("merge", *map(str, files), "-o", str(tmp))
        if proc.returncode != 0:
            raise RecordingError(f"rerun rrd merge failed: {' '.join(proc.stderr.split())[-2000:]}")

    return atomic_write_with(out_path, merge)
