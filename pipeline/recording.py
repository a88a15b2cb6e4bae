"""Rerun recordings of solved cases: columnar logging per worker, blueprint, subset extraction.

One ``.rrd`` file per chunk of cases.  Every file carries the same application id
(:data:`APP_ID`) and the same recording id, so the viewer pools all files of a run into one
recording (``rerun a.rrd b.rrd ...`` or ``rerun rrd merge``).  Files are written atomically: to a
temporary ``.<name>.<pid>.<random>.tmp`` in the same directory, the stream is closed (footer written), then
``os.replace`` gives it its final name.

Entity layout
-------------
The viewer's entity path filters only support a trailing ``/**`` (no ``*`` inside a path,
rerun 0.41), so every view's content must be a subtree.  The quantity therefore comes first and
the case second::

    /position/<case_id>/<method>          Scalars on timeline "time" (duration, seconds)
    /velocity/<case_id>/<method>
    /acceleration/<case_id>/<method>
    /jerk/<case_id>/<method>
    /convergence/S_v/<case_id>            Scalars on timeline "iteration" (sequence)
    /convergence/zeta/<case_id>
    /convergence/zeta_v/<case_id>
    /convergence/residual/<case_id>
    /convergence/log10_abs_residual/<case_id>
    /info/<case_id>                       static TextDocument (markdown table of the info),
                                          and a one-line TextLog at time 0 / iteration 0
                                          (a text-document view shows one document only, a
                                          text-log view lists every case)

``<case_id>`` and ``<method>`` are single path parts, escaped with
``rr.escape_entity_path_part``.  Every series entity has a static ``SeriesLines`` (color, name):
one color per method (:data:`METHOD_COLORS`); convergence series are colored per case.

Non-finite samples (``zeta = ±inf`` before the iteration enters the domain, a zero residual's
``log10``) are logged as NaN: the row stays (the iteration index is kept) and the viewer draws a
gap there.  Finite samples round-trip bit-exactly; times to 1 ns.

Streams and threads
-------------------
rerun-sdk 0.41 does not free a closed ``RecordingStream`` (rerun issue #2116), and
``rec.save(path, default_blueprint=bp)`` creates one more (blueprint) stream per call: measured
200 open/log/close cycles in one process, +4 OS threads and +1.3 to 2.4 MB RSS per file.  This module
therefore keeps ONE data stream and ONE blueprint stream per process and thread (created lazily in
the worker, never inherited across ``fork``: the cache is keyed by pid) and only switches their
file sink per chunk; each file is still complete (footer) when :func:`write_chunk_recording`
returns, so workers may leave through ``os._exit``.  Threads and RSS then stay flat.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import uuid
import warnings
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import LazyStore, RrdReader

from .errors import RecordingError

__all__ = [
    "APP_ID",
    "DERIVATIVES",
    "METHODS",
    "METHOD_COLORS",
    "TRACE_QUANTITIES",
    "CaseRecording",
    "RecordingError",
    "write_chunk_recording",
    "default_blueprint",
    "read_recording",
    "read_info",
    "recording_ids",
    "extract_cases",
    "case_entity_filters",
    "rerun_cli",
    "viewer_command",
    "web_viewer_url",
    "open_viewer",
    "verify",
    "merge_recordings",
]

APP_ID = "iostv-hf"
"""Application id of every recording written by the pipeline."""

DERIVATIVES = ("position", "velocity", "acceleration", "jerk")
"""Names of the rows of a profile ``Y`` (shape ``(4, M)``), and top-level entity of each."""

METHODS = ("homotopy", "williams", "toppra_path", "toppra_waypoints", "ruckig")
"""Known method names, in legend order."""

METHOD_COLORS: dict[str, tuple[int, int, int]] = {
    "homotopy": (31, 119, 180),  # blue
    "williams": (255, 127, 14),  # orange
    "toppra_path": (44, 160, 44),  # green
    "toppra_waypoints": (214, 39, 40),  # red
    "ruckig": (148, 103, 189),  # purple
}
"""One color per method, used for every series of that method in every file."""

TRACE_QUANTITIES = ("S_v", "zeta", "zeta_v", "residual", "log10_abs_residual")
"""Entities under ``/convergence``: the trace columns and ``log10(|residual|)``."""

_TRACE_COLUMNS = ("i", "S_v", "zeta", "zeta_v", "residual")

# Colors for unknown methods and for per-case convergence series (tab10 without the five above).
_EXTRA_PALETTE = (
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
)

_BLUEPRINT_NAMESPACE = uuid.UUID("8f0c7c1e-93c5-4f5e-9d6a-4b7f0d2a6e11")



@dataclass
class CaseRecording:
    """Everything recorded of one solved case.

    Attributes
    ----------
    case_id : str
        Unique id of the case within the run (one entity path part; no control characters).
    info : dict[str, object]
        Inputs and key results, shown as a static markdown table at ``/info/<case_id>``.
    profiles : dict[str, tuple[numpy.ndarray, numpy.ndarray]]
        Method name (``"homotopy"``, ``"williams"``, ``"toppra_path"``, ``"toppra_waypoints"``,
        ``"ruckig"``, or another name) to ``(t, Y)``: ``t`` of shape ``(M,)`` in seconds,
        ``Y`` of shape ``(4, M)`` (position, velocity, acceleration, jerk; fewer rows are
        accepted and log the first derivatives only).
    trace : pandas.DataFrame or None
        Fixed-point convergence trace with columns ``i, S_v, zeta, zeta_v, residual``
        (``i`` integer iteration numbers), or None.
    """

    case_id: str
    info: dict[str, object] = field(default_factory=dict)
    profiles: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    trace: pd.DataFrame | None = None


# --------------------------------------------------------------------------------------------
# Entity paths, colors, text


def _part(name: str, what: str) -> str:
    if not isinstance(name, str) or not name:
        raise ValueError(f"{what} must be a non-empty string, got {name!r}")
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        raise ValueError(f"{what} must not contain control characters, got {name!r}")
    return rr.escape_entity_path_part(name)


_UNESCAPE = re.compile(r"\\(.)")


def _unpart(part: str) -> str:
    return _UNESCAPE.sub(r"\1", part)


def _profile_entity(derivative: str, case_id: str, method: str) -> str:
    return f"/{derivative}/{_part(case_id, 'case_id')}/{_part(method, 'method')}"


def _trace_entity(quantity: str, case_id: str) -> str:
    return f"/convergence/{quantity}/{_part(case_id, 'case_id')}"


def _info_entity(case_id: str) -> str:
    return f"/info/{_part(case_id, 'case_id')}"


def case_entity_filters(case_ids: Iterable[str]) -> list[str]:
    """Entity path filter expressions selecting everything recorded of the given cases.

    Parameters
    ----------
    case_ids : iterable of str
        Case ids.

    Returns
    -------
    list of str
        ``+ <subtree>/**`` expressions (profiles, convergence, info), usable as view contents or
        with ``LazyChunkStream.filter(content=...)``.
    """
    out = []
    for case_id in case_ids:
        p = _part(case_id, "case_id")
        out += [f"+ /{d}/{p}/**" for d in DERIVATIVES]
        out += [f"+ /convergence/{q}/{p}/**" for q in TRACE_QUANTITIES]
        out.append(f"+ /info/{p}/**")
    return out


def _stable_color(key: str) -> tuple[int, int, int]:
    return _EXTRA_PALETTE[zlib.crc32(key.encode()) % len(_EXTRA_PALETTE)]


def _method_color(method: str) -> tuple[int, int, int]:
    return METHOD_COLORS.get(method) or _stable_color(method)


def _cell(value: object) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        text = repr(value)
    elif isinstance(value, np.ndarray):
        text = np.array2string(value, separator=", ", max_line_width=10**6)
    else:
        text = str(value)
    return text.replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def _short(value: object) -> str:
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return f"{value:.6g}"
    return " ".join(str(value).split())


def _info_line(case: CaseRecording) -> str:
    fields = ", ".join(f"{k}={_short(v)}" for k, v in case.info.items())
    return f"{case.case_id}: {fields}" if fields else case.case_id


def _info_markdown(case: CaseRecording) -> str:
    lines = [f"### case `{case.case_id}`", "", "| key | value |", "|---|---|"]
    lines += [f"| {_cell(k)} | {_cell(v)} |" for k, v in case.info.items()]
    methods = ", ".join(case.profiles) or "none"
    lines += [f"| methods recorded | {methods} |"]
    if case.trace is not None:
        lines += [f"| trace iterations | {len(case.trace)} |"]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Validation: everything is checked (and converted) before a file is opened


def _finite_or_nan(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if np.isfinite(values).all():
        return values
    return np.where(np.isfinite(values), values, np.nan)


def _checked_profile(case_id: str, method: str, profile: object) -> tuple[np.ndarray, np.ndarray]:
    where = f"case {case_id!r}, method {method!r}"
    try:
        t, y = profile  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{where}: profile must be a pair (t, Y)") from None
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"{where}: t must have shape (M,), got {t.shape}")
    if y.ndim == 1:
        y = y[np.newaxis]
    if y.ndim != 2 or not 1 <= y.shape[0] <= len(DERIVATIVES) or y.shape[1] != t.shape[0]:
        raise ValueError(f"{where}: Y must have shape (4, {t.shape[0]}), got {y.shape}")
    if not np.isfinite(t).all():
        raise ValueError(f"{where}: t has non-finite values")
    return t, y


def _checked_trace(case_id: str, trace: pd.DataFrame) -> dict[str, np.ndarray]:
    missing = [c for c in _TRACE_COLUMNS if c not in trace.columns]
    if missing:
        raise ValueError(f"case {case_id!r}: trace lacks columns {missing}")
    try:
        i = pd.to_numeric(trace["i"]).to_numpy(dtype=np.float64, na_value=np.nan)
    except (TypeError, ValueError):
        raise ValueError(f"case {case_id!r}: trace column 'i' must hold integers") from None
    if not (np.isfinite(i).all() and np.array_equal(i, np.round(i))):
        raise ValueError(f"case {case_id!r}: trace column 'i' must hold integers")
    columns = {"i": i.astype(np.int64)}
    for name in _TRACE_COLUMNS[1:]:
        columns[name] = trace[name].to_numpy(dtype=np.float64, na_value=np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        columns["log10_abs_residual"] = np.log10(np.abs(columns["residual"]))
    return columns


# --------------------------------------------------------------------------------------------
# Per-process, per-thread streams (rerun #2116: closed streams are never freed)


class _Streams:
    """One data stream and one blueprint stream, reused for every file of this thread."""

    def __init__(self, recording_id: str) -> None:
        self.pid = os.getpid()
        self.recording_id = recording_id
        self.rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        self.blueprint: rrb.Blueprint | None = None
        self.bp_stream: rr.RecordingStream | None = None

    def _blueprint_storage(self) -> object | None:
        """A fresh in-memory blueprint for one file, from the reused blueprint stream.

        Returns None if this rerun-sdk lacks the internals used (then the public, leaking
        ``rec.save(path, default_blueprint=...)`` is used).
        """
        try:
            from rerun_bindings import rerun_bindings as bindings

            if self.bp_stream is None:
                native = bindings.new_blueprint(
                    application_id=APP_ID,
                    make_default=False,
                    make_thread_default=False,
                    default_enabled=True,
                )
                self.bp_stream = rr.RecordingStream._from_native(native)
                self.bp_stream.set_time("blueprint", sequence=0)
                self.blueprint = default_blueprint()
            storage = self.bp_stream.memory_recording().storage
            self.blueprint._log_to_stream(self.bp_stream)  # type: ignore[union-attr]
            return storage
        except (ImportError, AttributeError, TypeError):  # pragma: no cover - other rerun-sdk
            return None

    def attach(self, path: Path, blueprint: bool) -> None:
        """Send everything logged from now on to ``path`` (with the blueprint if asked)."""
        if blueprint:
            storage = self._blueprint_storage()
            if storage is not None:
                from rerun_bindings import rerun_bindings as bindings

                bindings.save(
                    path=str(path),
                    default_blueprint=storage,
                    recording=self.rec.to_native(),
                    write_footer=True,
                )
                return
            self.rec.save(path, default_blueprint=default_blueprint())  # pragma: no cover
        else:
            self.rec.save(path)

    def close(self) -> None:
        """Flush and finalize the file sink (footer written, file closed)."""
        self.rec.flush()
        self.rec.disconnect()


_local = threading.local()
_inherited: list[object] = []  # streams inherited through fork: kept, never used nor destroyed


def _streams(recording_id: str) -> _Streams:
    current: _Streams | None = getattr(_local, "streams", None)
    if current is not None and current.pid != os.getpid():
        _inherited.append(current)  # a parent's stream: unusable in this child (fork)
        current = None
    if current is None or current.recording_id != recording_id:
        current = _Streams(recording_id)
        _local.streams = current
    return current


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_atomically(
    path: str | os.PathLike[str],
    recording_id: str,
    blueprint: bool,
    send: Callable[[rr.RecordingStream], None],
) -> Path:
    path = Path(path)
    if path.suffix != ".rrd":
        raise ValueError(f"recording path must end in .rrd, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    streams = _streams(str(recording_id))
    try:
        streams.attach(tmp, blueprint)
        try:
            send(streams.rec)
        finally:
            streams.close()
        _fsync(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


# --------------------------------------------------------------------------------------------
# Writing


def write_chunk_recording(
    path: str | os.PathLike[str],
    recording_id: str,
    cases: Sequence[CaseRecording],
    *,
    blueprint: bool = True,
) -> Path:
    """Write one chunk's cases to a complete ``.rrd`` file, atomically.

    Call it in the worker that solved the chunk.  All inputs are validated before the file is
    opened; the stream is flushed and its file finalized before returning, so the worker may
    exit through ``os._exit``.

    Parameters
    ----------
    path : str or os.PathLike
        Final file name (``.rrd``).  A temporary ``.<name>.<pid>.<rand>.tmp`` in the same
        directory is written first, then renamed with ``os.replace``.
    recording_id : str
        The run's recording id, the same for every chunk, so the files form one recording.
    cases : sequence of CaseRecording
        The chunk's cases; case ids must be unique.
    blueprint : bool, optional
        Embed :func:`default_blueprint` as the default blueprint (default True).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        On a malformed case (shapes, duplicate ids, trace columns); nothing is written then.
    """
    prepared = _prepare(cases)

    def send(rec: rr.RecordingStream) -> None:
        for entity, components in prepared.static:
            rec.log(entity, *components, static=True, strict=True)
        for entity, index, values in prepared.series:
            rr.send_columns(
                entity,
                indexes=[index],
                columns=rr.Scalars.columns(scalars=values),
                recording=rec,
                strict=True,
            )
        for entity, line in prepared.info_log:
            rr.send_columns(
                entity,
                indexes=[
                    rr.TimeColumn("time", duration=[0.0]),
                    rr.TimeColumn("iteration", sequence=[0]),
                ],
                columns=rr.TextLog.columns(text=[line]),
                recording=rec,
                strict=True,
            )

    return _write_atomically(path, recording_id, blueprint, send)


@dataclass
class _Prepared:
    static: list[tuple[str, tuple[object, ...]]]
    series: list[tuple[str, rr.TimeColumn, np.ndarray]]
    info_log: list[tuple[str, str]]


def _prepare(cases: Sequence[CaseRecording]) -> _Prepared:
    seen: set[str] = set()
    static: list[tuple[str, tuple[object, ...]]] = []
    series: list[tuple[str, rr.TimeColumn, np.ndarray]] = []
    info_log: list[tuple[str, str]] = []
    for case in cases:
        if not isinstance(case, CaseRecording):
            raise TypeError(f"cases must be CaseRecording objects, got {type(case).__name__}")
        cid = case.case_id
        _part(cid, "case_id")
        if cid in seen:
            raise ValueError(f"duplicate case_id {cid!r}")
        seen.add(cid)
        static.append(
            (
                _info_entity(cid),
                (rr.TextDocument(_info_markdown(case), media_type="text/markdown"),),
            )
        )
        # The same case list on both timelines, for the text-log views of both tabs.
        info_log.append((_info_entity(cid), _info_line(case)))
        for method, profile in case.profiles.items():
            _part(method, "method")
            t, y = _checked_profile(cid, method, profile)
            time = rr.TimeColumn("time", duration=t)
            color = _method_color(method)
            for k in range(y.shape[0]):
                entity = _profile_entity(DERIVATIVES[k], cid, method)
                style = rr.SeriesLines(colors=[color], names=[f"{method} {cid}"])
                static.append((entity, (style,)))
                series.append((entity, time, _finite_or_nan(y[k])))
        if case.trace is not None:
            columns = _checked_trace(cid, case.trace)
            iteration = rr.TimeColumn("iteration", sequence=columns["i"])
            color = _stable_color(cid)
            for quantity in TRACE_QUANTITIES:
                entity = _trace_entity(quantity, cid)
                style = rr.SeriesLines(colors=[color], names=[f"{quantity} {cid}"])
                static.append((entity, (style,)))
                series.append((entity, iteration, _finite_or_nan(columns[quantity])))
    return _Prepared(static, series, info_log)


# --------------------------------------------------------------------------------------------
# Blueprint


def _fix_ids(container: rrb.Container, prefix: str = "root") -> None:
    """Give containers and views deterministic ids, so that every file has the same layout."""
    container.id = uuid.uuid5(_BLUEPRINT_NAMESPACE, prefix)
    for k, sub in enumerate(container.contents):
        name = f"{prefix}/{k}"
        if isinstance(sub, rrb.Container):
            _fix_ids(sub, name)
        else:
            sub.id = uuid.uuid5(_BLUEPRINT_NAMESPACE, name)


def default_blueprint(tab: str = "profiles") -> rrb.Blueprint:
    """The default layout: two tabs, one per timeline.

    Tab "profiles" (timeline ``time``): a 2×2 grid of time-series views, one per derivative
    (``/position/**``, ``/velocity/**``, ``/acceleration/**``, ``/jerk/**``: all cases, all
    methods, one color per method), and a text-log view of the cases (one line per case).
    Tab "convergence" (timeline ``iteration``): one view per trace quantity (``S_v``, ``zeta``,
    ``zeta_v``, ``residual``, ``log10 |residual|``) and the same case list.

    All time-series views plot along the one active timeline of the time panel, and profiles
    and traces live on different timelines, so they are on separate tabs, and the convergence
    views' titles say which timeline to select.  The full info of a case is the markdown
    document at ``/info/<case_id>`` (select it to read it): a text-document view shows one
    document only, so the list uses the one-line text logs.

    Parameters
    ----------
    tab : {"profiles", "convergence"}, optional
        The tab shown first, and the time panel's timeline accordingly.

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    if tab not in ("profiles", "convergence"):
        raise ValueError(f"tab must be 'profiles' or 'convergence', got {tab!r}")
    # The method colors are the same in the four views: one legend (position's) is the key;
    # legends are toggled in the selection panel.
    legend = rrb.PlotLegend(corner="RightTop", visible=True)
    no_legend = rrb.PlotLegend(visible=False)
    profiles = [
        rrb.TimeSeriesView(
            origin=f"/{d}",
            contents="$origin/**",
            name=d,
            plot_legend=legend if d == "position" else no_legend,
        )
        for d in DERIVATIVES
    ]
    titles = {
        "S_v": "S_v",
        "zeta": "zeta",
        "zeta_v": "zeta_v",
        "residual": "residual",
        "log10_abs_residual": "log10 |residual|",
    }
    convergence = [
        rrb.TimeSeriesView(
            origin=f"/convergence/{q}",
            contents="$origin/**",
            name=f"{titles[q]} (timeline: iteration)",
            plot_legend=legend,
        )
        for q in TRACE_QUANTITIES
    ]
    root = rrb.Tabs(
        rrb.Horizontal(
            rrb.Grid(*profiles, grid_columns=2),
            rrb.TextLogView(origin="/info", contents="$origin/**", name="cases"),
            column_shares=[3, 1],
            name="profiles",
        ),
        rrb.Horizontal(
            rrb.Grid(*convergence, grid_columns=2),
            rrb.TextLogView(origin="/info", contents="$origin/**", name="cases (iteration)"),
            column_shares=[3, 1],
            name="convergence",
        ),
        active_tab=0 if tab == "profiles" else 1,
        name="iostv-hf",
    )
    _fix_ids(root)
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline="time" if tab == "profiles" else "iteration", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )


# --------------------------------------------------------------------------------------------
# Reading


def _paths(paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> list[Path]:
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    out = [Path(p) for p in paths]
    for p in out:
        if not p.is_file():
            raise RecordingError(f"recording file not found: {p}")
    return out


def _reader(path: Path) -> RrdReader:
    """Rerun's reader on a complete file (a file without footer is an incomplete write)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "RRD file has no footer/manifest" is only a warning
        try:
            return RrdReader(path)
        except (Warning, ValueError, RuntimeError, OSError) as exc:
            raise RecordingError(f"cannot read recording {path}: {exc}") from exc


def _open_store(path: Path) -> LazyStore:
    try:
        return _reader(path).store()
    except (ValueError, RuntimeError, OSError) as exc:
        raise RecordingError(f"cannot read recording {path}: {exc}") from exc


def read_recording(
    paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
) -> pd.DataFrame:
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
    for path in _paths(paths):
        store = _open_store(path)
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


def read_info(
    paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
) -> dict[str, str]:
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
    for path in _paths(paths):
        store = _open_store(path)
        stream = store.stream().filter(content="/info/**", is_static=True, components="TextDocument:text")
        for chunk in stream:
            parts = chunk.entity_path.strip("/").split("/", 1)
            if len(parts) != 2:
                continue
            texts = chunk.to_record_batch().column("TextDocument:text")
            flat = pc.list_flatten(texts) if pa.types.is_list(texts.type) else texts
            if len(flat):
                out[_unpart(parts[1])] = flat[len(flat) - 1].as_py()
    return out


def recording_ids(
    paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
) -> set[tuple[str, str]]:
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
    for path in _paths(paths):
        entries = _reader(path).recordings()
        out |= {(e.application_id, e.recording_id) for e in entries}
    return out


# --------------------------------------------------------------------------------------------
# Extraction


def extract_cases(
    paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    case_ids: Iterable[str],
    out_path: str | os.PathLike[str],
    *,
    blueprint: bool = True,
) -> Path:
    """Write a small ``.rrd`` holding only the given cases (and the blueprint), atomically.

    Reads the chunk files lazily with Rerun's reader, keeps the chunks under the cases'
    subtrees (:func:`case_entity_filters`) and sends them to a new file with the same
    application and recording id, so it can be opened alone or next to the full run.

    Parameters
    ----------
    paths : path or iterable of paths
        The run's chunk files (all with the same recording id).
    case_ids : iterable of str
        Cases to keep; ids not found in the files raise.
    out_path : str or os.PathLike
        Output ``.rrd`` file.
    blueprint : bool, optional
        Embed :func:`default_blueprint` (default True).

    Returns
    -------
    pathlib.Path
        ``out_path``.

    Raises
    ------
    RecordingError
        If the files hold several recordings or a requested case is absent.
    """
    files = _paths(paths)
    wanted = list(dict.fromkeys(case_ids))
    if not wanted:
        raise ValueError("extract_cases needs at least one case id")
    ids = recording_ids(files)
    if len(ids) != 1:
        raise RecordingError(f"files hold {len(ids)} recordings, expected one: {sorted(ids)}")
    ((app_id, recording_id),) = ids
    if app_id != APP_ID:
        raise RecordingError(f"application id {app_id!r} is not {APP_ID!r}")
    present = {cid for cid in read_info(files)}
    absent = [c for c in wanted if c not in present]
    if absent:
        raise RecordingError(f"cases not found in the recording: {absent}")
    filters = case_entity_filters(wanted)

    def send(rec: rr.RecordingStream) -> None:
        for path in files:
            rr.send_chunks(_open_store(path).stream().filter(content=filters), recording=rec)

    return _write_atomically(out_path, recording_id, blueprint, send)


# --------------------------------------------------------------------------------------------
# The rerun CLI: viewer, verification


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


def viewer_command(
    paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    *,
    web: bool = False,
    bind: str = "127.0.0.1",
    web_viewer_port: int | None = None,
    grpc_port: int | None = None,
) -> list[str]:
    """The command line that opens the files in the Rerun viewer.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files (the viewer pools files with the same recording id).
    web : bool, optional
        Serve the web viewer over HTTP instead of opening the native viewer (machines without
        a display): adds ``--serve-web --bind BIND`` and the ports given.
    bind : str, optional
        Address to bind with ``web`` (default ``127.0.0.1``).
    web_viewer_port, grpc_port : int, optional
        Ports of the web viewer (HTTP, default 9090) and of the gRPC server (default 9876).

    Returns
    -------
    list of str
        ``[rerun, a.rrd, b.rrd, ...]`` (plus the web options).
    """
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    cmd = [rerun_cli(), *(str(p) for p in paths)]
    if web:
        cmd += ["--serve-web", "--bind", bind]
        if web_viewer_port is not None:
            cmd += ["--web-viewer-port", str(int(web_viewer_port))]
        if grpc_port is not None:
            cmd += ["--port", str(int(grpc_port))]
    return cmd


def web_viewer_url(web_viewer_port: int = 9090, grpc_port: int = 9876, host: str = "127.0.0.1") -> str:
    """URL of the web viewer started by ``viewer_command(..., web=True)``.

    Parameters
    ----------
    web_viewer_port, grpc_port : int, optional
        The ports given to :func:`viewer_command`.
    host : str, optional
        Host to reach the server at.

    Returns
    -------
    str
        ``http://HOST:PORT/?url=rerun%2Bhttp%3A%2F%2FHOST%3AGRPC%2Fproxy``.
    """
    from urllib.parse import quote

    data = quote(f"rerun+http://{host}:{grpc_port}/proxy", safe="")
    return f"http://{host}:{web_viewer_port}/?url={data}"


def open_viewer(
    paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]],
    web: bool = False,
    **options: object,
) -> subprocess.Popen[bytes]:
    """Open the files in the Rerun viewer, without waiting for it.

    Parameters
    ----------
    paths : path or iterable of paths
        ``.rrd`` files.
    web : bool, optional
        Serve the web viewer (``--serve-web``) instead of the native one.
    **options
        ``bind``, ``web_viewer_port``, ``grpc_port``: see :func:`viewer_command`.

    Returns
    -------
    subprocess.Popen
        The viewer process, in a new session: stop it with
        ``os.killpg(proc.pid, signal.SIGTERM)``.
    """
    files = _paths(paths)
    cmd = viewer_command(files, web=web, **options)  # type: ignore[arg-type]
    return subprocess.Popen(cmd, start_new_session=True)


def _cli_env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("CI", "1")  # no first-run analytics notice
    return env


def verify(paths: str | os.PathLike[str] | Iterable[str | os.PathLike[str]]) -> None:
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
    files = _paths(paths)
    if not files:
        return
    proc = subprocess.run(
        [rerun_cli(), "rrd", "verify", *map(str, files)],
        capture_output=True,
        text=True,
        env=_cli_env(),
        check=False,
    )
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
    files = _paths(paths)
    out = Path(out_path)
    tmp = _temporary(out)
    proc = subprocess.run(
        [rerun_cli(), "rrd", "merge", *map(str, files), "-o", str(tmp)],
        capture_output=True,
        text=True,
        env=_cli_env(),
        check=False,
    )
    if proc.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RecordingError(f"rerun rrd merge failed: {' '.join(proc.stderr.split())[-2000:]}")
    os.replace(tmp, out)
    return out
