"""Reading recording files back with Rerun's own reader: batches, samples, info texts, ids."""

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
from .batches import Batch, InfoBatch
from .entities import DERIVATIVES, SIGNALS, TRACE_METHOD, WAYPOINTS, split_entity

__all__ = ["Paths", "rrd_files", "rrd_reader", "open_store", "read_batches", "read_recording",
           "read_info", "recording_ids", "case_entity_filters"]

Paths = str | os.PathLike[str] | Iterable[str | os.PathLike[str]]
"""One ``.rrd`` file or several."""

#: The top-level entities holding series and info texts.
_SERIES_PREFIXES = tuple(f"/{q}/" for q in (*DERIVATIVES, *SIGNALS, "convergence", "info"))
_SAMPLE_COLUMNS = ("entity", "quantity", "method", "case_id", "timeline", "index", "value")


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


# --------------------------------------------------------------------------------------------
# Static metadata: per entity its series' cases, names, colours (and an info batch's document)


def _flat(column: pa.Array) -> pa.Array:
    """The values of a static chunk's component (one row: the last one)."""
    last = column[len(column) - 1:]
    return pc.list_flatten(last) if pa.types.is_list(last.type) else last


def _static(store: LazyStore) -> dict[str, dict[str, pa.Array]]:
    out: dict[str, dict[str, pa.Array]] = {}
    for chunk in store.stream().filter(is_static=True):
        entity = chunk.entity_path
        if not entity.startswith(_SERIES_PREFIXES):
            continue
        batch = chunk.to_record_batch()
        fields = out.setdefault(entity, {})
        for name in batch.schema.names:
            if not name.startswith("rerun."):
                fields[name] = _flat(batch.column(name))
    return out


def _case_entities(static: dict, case_ids: set[str] | None) -> dict[str, dict]:
    """The entities holding series of the given cases (all with None)."""
    return {e: f for e, f in static.items() if "case_id" in f
            and (case_ids is None or not case_ids.isdisjoint(f["case_id"].to_pylist()))}


def case_entity_filters(paths: Paths, case_ids: Iterable[str]) -> list[str]:
    """Entity path filter expressions selecting the entities that hold the given cases.

    A batch entity holds several cases, so this selects whole batches (a superset of the cases:
    :func:`pipeline.recording.extract_cases` cuts them).

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.
    case_ids : iterable of str
        Case ids.

    Returns
    -------
    list of str
        ``+ <entity>`` expressions (profiles, convergence, info), usable as view contents or
        with ``LazyChunkStream.filter(content=...)``.
    """
    wanted = set(case_ids)
    out: list[str] = []
    for path in rrd_files(paths):
        out += [f"+ {e}" for e in _case_entities(_static(open_store(path)), wanted)]
    return sorted(set(out))


# --------------------------------------------------------------------------------------------
# Batches


def _temporal(store: LazyStore, component: str, entities: list[str]) -> dict[str, list]:
    """Per entity the chunks' record batches of one component (only these entities)."""
    out: dict[str, list] = {}
    if not entities:
        return out
    content = [f"+ {e}" for e in entities]
    for chunk in store.stream().filter(content=content, is_static=False, components=component):
        out.setdefault(chunk.entity_path, []).append((chunk.timeline_names, chunk.to_record_batch()))
    return out


def _index(batch: pa.RecordBatch, timeline: str) -> np.ndarray:
    index = batch.column(timeline)
    if pa.types.is_duration(index.type) or pa.types.is_timestamp(index.type):
        index = index.cast(pa.int64())
    return index.to_numpy(zero_copy_only=False).astype(np.int64)


def _series_batch(entity: str, fields: dict, parts: list) -> Batch:
    case_ids = fields["case_id"].to_pylist()
    k = len(case_ids)
    index_parts, value_parts = [], []
    trace = parts and entity.startswith("/convergence/")
    timeline = "iteration" if trace else "time"
    for _, rb in parts:
        scalars = rb.column("Scalars:scalars")
        values = pc.list_flatten(scalars).to_numpy(zero_copy_only=False).astype(np.float64)
        index_parts.append(_index(rb, timeline))
        value_parts.append(values.reshape(len(rb), k))
    index = np.concatenate(index_parts) if index_parts else np.zeros(0, np.int64)
    values = np.concatenate(value_parts) if value_parts else np.zeros((0, k))
    order = np.argsort(index, kind="stable")
    index, values = index[order], values[order]
    p = split_entity(entity)
    # a robot joint's series: /<quantity>/<joint>/<method>/<batch>; else /<quantity>/<method>/..
    style = "SeriesPoints" if p[0] != "convergence" and p[-2] == WAYPOINTS else "SeriesLines"
    names = fields[f"{style}:names"].to_pylist() if f"{style}:names" in fields else [""] * k
    rgba = (fields[f"{style}:colors"].to_numpy(zero_copy_only=False).astype(np.uint32)
            if f"{style}:colors" in fields else np.zeros(k, np.uint32))
    colors = np.stack([(rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255], axis=1)
    joint = ""
    if p[0] == "convergence":
        quantity = p[1] if len(p) == 3 else f"{p[1]}[{p[3]}]"  # via point p[3]'s series
        kind, method, key = "trace", TRACE_METHOD, p[2]
        first = fields["first"].to_numpy(zero_copy_only=False).astype(np.int64)
        count = fields["count"].to_numpy(zero_copy_only=False).astype(np.int64)
    else:
        kind = "waypoints" if style == "SeriesPoints" else "profile"
        if len(p) == 4:  # a robot joint's profile, waypoints or signal
            joint = p[1]
        quantity, method, key = p[0], *p[-2:]
        first, count = np.zeros(k, np.int64), np.full(k, index.size, np.int64)
    return Batch(kind, quantity, method, key, index, values, case_ids, names,
                 colors.astype(np.uint8), first, count, joint)


def _info_batch(entity: str, fields: dict, parts: list) -> InfoBatch:
    case_ids = fields["case_id"].to_pylist()
    lines: list[str] = []
    for _, rb in parts:
        lines += pc.list_flatten(rb.column("TextLog:text")).to_pylist()
    document = fields["TextDocument:text"].to_pylist()[-1] if "TextDocument:text" in fields else ""
    table = document.splitlines()
    sep = next((i for i, line in enumerate(table) if line.startswith("| --- ")), len(table))
    rows = table[sep + 1:]
    if len(rows) != len(case_ids) or len(lines) != len(case_ids):
        raise RecordingError(f"{entity}: {len(case_ids)} cases but {len(rows)} info rows and "
                             f"{len(lines)} case-list lines")
    return InfoBatch(split_entity(entity)[1], case_ids, lines, "\n".join(table[:sep + 1]), rows)


def read_batches(paths: Paths, case_ids: Iterable[str] | None = None, *, series: bool = True
                 ) -> tuple[list[Batch], list[InfoBatch]]:
    """The column batches and info batches of the files (those holding the given cases).

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.
    case_ids : iterable of str, optional
        Read only the batches that hold one of these cases (whole batches; default: all).
    series : bool, optional
        Read the series batches (default True); False reads the info batches only.

    Returns
    -------
    (list of Batch, list of InfoBatch)
    """
    wanted = None if case_ids is None else set(case_ids)
    batches: list[Batch] = []
    infos: list[InfoBatch] = []
    for path in rrd_files(paths):
        store = open_store(path)
        entities = _case_entities(_static(store), wanted)
        texts = [e for e in entities if e.startswith("/info/")]
        if series:
            names = [e for e in entities if not e.startswith("/info/")]
            chunks = _temporal(store, "Scalars:scalars", names)
            batches += [_series_batch(e, entities[e], chunks.get(e, [])) for e in names]
        logs = _temporal(store, "TextLog:text", texts)
        infos += [_info_batch(e, entities[e], logs.get(e, [])) for e in texts]
    return batches, infos


# --------------------------------------------------------------------------------------------
# Samples and info texts


def read_recording(paths: Paths) -> pd.DataFrame:
    """All scalar samples of one or more recording files, in long form, one row per sample.

    Read with Rerun's own reader (``rerun.chunk.RrdReader(path).store()``, which needs the
    file's footer, so an incomplete file raises).

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.

    Returns
    -------
    pandas.DataFrame
        Columns ``entity`` (the batch entity holding the series), ``quantity`` (a derivative,
        a robot's signal or a trace quantity), ``method`` (``"waypoints"`` for the waypoints,
        quantity ``position``), ``case_id``, ``timeline`` (``"time"`` or
        ``"iteration"``), ``index`` (int64: nanoseconds on ``time``, iteration number on
        ``iteration``) and ``value`` (float64, NaN where a non-finite value was logged), sorted
        by case, method, quantity and index.

    Raises
    ------
    RecordingError
        If a file is missing or cannot be read.
    """
    batches, _ = read_batches(paths)
    frames = []
    for b in batches:
        cols = np.repeat(np.arange(b.count.size), b.count)  # series j on its rows only
        offsets = np.cumsum(b.count) - b.count
        rows = np.arange(cols.size) + np.repeat(b.first - offsets, b.count)
        frames.append(pd.DataFrame({
            "entity": b.entity, "quantity": b.quantity, "method": b.method,
            "case_id": np.asarray(b.case_ids, dtype=object)[cols], "timeline": b.timeline,
            "index": b.index[rows], "value": b.values[rows, cols]}))
    if not frames:
        return pd.DataFrame({c: pd.Series(dtype=np.int64 if c == "index" else np.float64
                                          if c == "value" else object) for c in _SAMPLE_COLUMNS})
    out = pd.concat(frames, ignore_index=True)[list(_SAMPLE_COLUMNS)]
    out["index"] = out["index"].astype(np.int64)
    out["value"] = out["value"].astype(np.float64)
    return out.sort_values(["case_id", "method", "quantity", "index"], kind="stable",
                           ignore_index=True)


def read_info(paths: Paths) -> dict[str, str]:
    """The info text of every case in the files.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.

    Returns
    -------
    dict of str to str
        Case id to its line in the viewer's case list: ``<series> | case <id> | key=value, ...``
        (values at full precision).
    """
    _, infos = read_batches(paths, series=False)
    return {cid: line for info in infos for cid, line in zip(info.case_ids, info.lines, strict=True)}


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
