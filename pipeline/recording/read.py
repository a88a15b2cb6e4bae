"""Reading recording files back with Rerun's own reader: samples, info texts, recording ids."""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import LazyStore, RrdReader

from ..errors import RecordingError
from .entities import unescape_part

__all__ = ["Paths", "rrd_files", "rrd_reader", "open_store", "read_recording", "read_info",
           "recording_ids"]

Paths = str | os.PathLike[str] | Iterable[str | os.PathLike[str]]
"""One ``.rrd`` file or several."""


def rrd_files(paths: Paths) -> list[Path]:
    """The files named, each checked to exist (``RecordingError`` otherwise)."""
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    out = [Path(p) for p in paths]
    for p in out:
        if not p.is_file():
            raise RecordingError(f"recording file not found: {p}")
    return out


def rrd_reader(path: Path) -> RrdReader:
    """Rerun's reader on a complete file (a file without footer is an incomplete write)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "RRD file has no footer/manifest" is only a warning
        try:
            return RrdReader(path)
        except (Warning, ValueError, RuntimeError, OSError) as exc:
            raise RecordingError(f"cannot read recording {path}: {exc}") from exc


def open_store(path: Path) -> LazyStore:
    """The file's chunks, read lazily."""
    try:
        return rrd_reader(path).store()
    except (ValueError, RuntimeError, OSError) as exc:
        raise RecordingError(f"cannot read recording {path}: {exc}") from exc


def read_recording(paths: Paths) -> pd.DataFrame:
    """All scalar samples of one or more recording files, in long form.

    Read with Rerun's own reader (``rerun.chunk.RrdReader(path).store()``, which needs the
    file's footer, so an incomplete file raises).

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.

    Returns
    -------
    pandas.DataFrame
        Columns ``entity`` (str), ``timeline`` (str: ``"time"`` or ``"iteration"``), ``index``
        (int64: nanoseconds on ``time``, iteration number on ``iteration``) and ``value``
        (float64, NaN where a non-finite value was logged), sorted by entity, timeline, index.

    Raises
    ------
    RecordingError
        If a file is missing or cannot be read.
    """
    frames: list[pd.DataFrame] = []
    for path in rrd_files(paths):
        store = open_store(path)
        stream = store.stream().filter(is_static=False, components="Scalars:scalars")
        for chunk in stream:
            batch = chunk.to_record_batch()
            scalars = batch.column("Scalars:scalars")
            values = pc.list_flatten(scalars)
            parents = pc.list_parent_indices(scalars)
            for timeline in chunk.timeline_names:
                index = batch.column(timeline)
                if pa.types.is_duration(index.type) or pa.types.is_timestamp(index.type):
                    index = index.cast(pa.int64())
                frames.append(
                    pd.DataFrame(
                        {
                            "entity": chunk.entity_path,
                            "timeline": timeline,
                            "index": index.take(parents).to_numpy(zero_copy_only=False),
                            "value": values.to_numpy(zero_copy_only=False),
                        }
                    )
                )
    if not frames:
        return pd.DataFrame(
            {
                "entity": pd.Series(dtype=object),
                "timeline": pd.Series(dtype=object),
                "index": pd.Series(dtype=np.int64),
                "value": pd.Series(dtype=np.float64),
            }
        )
    out = pd.concat(frames, ignore_index=True)
    out["index"] = out["index"].astype(np.int64)
    out["value"] = out["value"].astype(np.float64)
    return out.sort_values(["entity", "timeline", "index"], kind="stable", ignore_index=True)


def read_info(paths: Paths) -> dict[str, str]:
    """The static info text of every case in the files.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.

    Returns
    -------
    dict of str to str
        Case id to its markdown info table.
    """
    out: dict[str, str] = {}
    for path in rrd_files(paths):
        store = open_store(path)
        stream = store.stream().filter(content="/info/**", is_static=True, components="TextDocument:text")
        for chunk in stream:
            parts = chunk.entity_path.strip("/").split("/", 1)
            if len(parts) != 2:
                continue
            texts = chunk.to_record_batch().column("TextDocument:text")
            flat = pc.list_flatten(texts) if pa.types.is_list(texts.type) else texts
            if len(flat):
                out[unescape_part(parts[1])] = flat[len(flat) - 1].as_py()
    return out


def recording_ids(paths: Paths) -> set[tuple[str, str]]:
    """The ``(application_id, recording_id)`` of the recording stores in the files.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.

    Returns
    -------
    set of (str, str)
    """
    out: set[tuple[str, str]] = set()
    for path in rrd_files(paths):
        entries = rrd_reader(path).recordings()
        out |= {(e.application_id, e.recording_id) for e in entries}
    return out
