"""Small files for the viewer: some cases of a run, copied out of its chunk files."""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import rerun as rr

from ..errors import RecordingError
from .batches import subset, subset_info
from .entities import APP_ID
from .read import Paths, read_batches, recording_ids, rrd_files
from .streams import write_rrd
from .write import robot_tabs, send_batches

__all__ = ["extract_cases"]


def extract_cases(
    paths: Paths,
    case_ids: Iterable[str],
    out_path: str | os.PathLike[str],
    *,
    blueprint: bool = True,
) -> Path:
    """Write a small ``.rrd`` holding only the given cases (and the blueprint), atomically.

    Reads the batches holding the cases with Rerun's reader (only those entities), keeps
    the cases' series and info (a batch cut to some cases gets a new name) and writes them with
    the same layout to a new file with the same application and recording id, so it can be
    opened alone or next to the full run.

    Parameters
    ----------
    paths : path or iterable of paths
        The run's chunk files (all with the same recording id).
    case_ids : iterable of str
        Cases to keep; ids not found in the files raise.
    out_path : str or os.PathLike
        Output ``.rrd`` file.
    blueprint : bool, optional
        Embed :func:`default_blueprint` (default True; with the robot tabs when the cases have
        a robot's signals).

    Returns
    -------
    pathlib.Path
        ``out_path``.

    Raises
    ------
    RecordingError
        If the files hold several recordings or a requested case is absent.
    """
    files = rrd_files(paths)
    wanted = list(dict.fromkeys(case_ids))
    if not wanted:
        raise ValueError("extract_cases needs at least one case id")
    ids = recording_ids(files)
    if len(ids) != 1:
        raise RecordingError(f"files hold {len(ids)} recordings, expected one: {sorted(ids)}")
    ((app_id, recording_id),) = ids
    if app_id != APP_ID:
        raise RecordingError(f"application id {app_id!r} is not {APP_ID!r}")
    batches, infos = read_batches(files, wanted)
    present = {cid for info in infos for cid in info.case_ids}
    absent = [c for c in wanted if c not in present]
    if absent:
        raise RecordingError(f"cases not found in the recording: {absent}")
    kept = [b for b in (subset(b, wanted) for b in batches) if b is not None]
    kept_infos = [i for i in (subset_info(i, wanted) for i in infos) if i is not None]

    def send(rec: rr.RecordingStream) -> None:
        send_batches(rec, kept, kept_infos)

    return write_rrd(out_path, recording_id, blueprint, send, robot=robot_tabs(kept))
