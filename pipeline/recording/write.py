"""Writing one chunk's cases: every input checked, then logged in column batches to one file.

Non-finite samples (``zeta = ±inf`` before the iteration enters the domain, a zero residual's
``log10``) are logged as NaN: the row stays (the iteration index is kept) and the viewer draws a
gap there.  Trace samples round-trip bit-exactly, profile samples as their float32 rounding
(:mod:`.batches`); times to 1 ns.  A case whose times are not finite or not representable in
int64 nanoseconds (:data:`MAX_TIME`) cannot be recorded: :func:`recording_problem` says why, so
that a chunk can leave it out and keep the others.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import rerun as rr

from .arm import checked_arm, send_arm
from .batches import (
    Batch,
    InfoBatch,
    block_batches,
    finite_or_nan,
    info_batch,
    profile_batches,
    signal_batches,
    trace_batches,
    waypoint_batches,
)
from .entities import (
    DERIVATIVES,
    SIGNALS,
    WAYPOINTS,
    CaseBlock,
    CaseRecording,
    path_part,
    trace_columns,
    trace_via_count,
)
from .streams import write_rrd

__all__ = ["MAX_TIME", "recording_problem", "recordable_cases", "write_chunk_recording", "send_batches",
           "has_signals", "robot_tabs"]

#: Largest |t| (seconds) a recording holds: Rerun stores times as int64 nanoseconds (2**63 ns is
#: 9.223e9 s; measured with rerun-sdk 0.41: 9.2234e9 s is written, 9.3e9 s makes the whole file fail
#: with "Time columns had nulls").
MAX_TIME = 9.2e9
#: Largest |iteration| on the sequence timeline (int64, with room to spare).
_MAX_ITERATION = 2**62
#: Marker radius of the waypoints in the viewer (ui points).
_WAYPOINT_SIZE = 4.0


def write_chunk_recording(
    path: str | os.PathLike[str],
    recording_id: str,
    cases: Sequence[CaseRecording] | CaseBlock,
    *,
    blueprint: bool = True,
    checked: Sequence[tuple] | CaseBlock | None = None,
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
    cases : sequence of CaseRecording, or CaseBlock
        The chunk's cases; case ids must be unique.  A block is written as its cases are,
        from whole arrays.
    blueprint : bool, optional
        Embed :func:`default_blueprint` as the default blueprint (default True); with its robot
        tabs when a case has signals (:attr:`CaseRecording.signals`).
    checked : sequence, optional
        The cases' checked contents from :func:`recordable_cases` (they are not checked again).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        On a malformed case (shapes, duplicate ids, trace columns); nothing is written then.
    """
    if isinstance(cases, CaseBlock):
        if checked is None:
            _, _, problems = _recordable_block(cases)
            if problems:
                raise ValueError(next(iter(problems.values())))
        _unique(cases.case_ids)
        batches, info = block_batches(cases), info_batch(cases)
        return write_rrd(path, recording_id, blueprint,
                         lambda rec: send_batches(rec, batches, [info] if info else []))
    cases = list(cases)
    checked = [_checked_case(case) for case in cases] if checked is None else list(checked)
    _unique(case.case_id for case in cases)
    arms = [(c.case_id, checked_arm(c.case_id, c.arm)) for c in cases if c.arm is not None]
    batches = profile_batches(cases, [p for p, _, _, _ in checked])
    batches += waypoint_batches(cases, [w for _, _, _, w in checked])
    batches += signal_batches(cases, [s for _, _, s, _ in checked])
    batches += trace_batches(cases, [t for _, t, _, _ in checked])
    info = info_batch(cases)

    def send(rec: rr.RecordingStream) -> None:
        send_batches(rec, batches, [info] if info else [])
        for case_id, arm in arms:
            send_arm(rec, case_id, arm)

    return write_rrd(path, recording_id, blueprint, send, robot=robot_tabs(batches))


def _unique(case_ids) -> None:
    seen: set[str] = set()
    for case_id in case_ids:
        if case_id in seen:
            raise ValueError(f"duplicate case_id {case_id!r}")
        seen.add(case_id)


def has_signals(batches: Sequence[Batch]) -> bool:
    """Whether the batches hold a robot's signals (the file then gets the robot tabs)."""
    return any(b.quantity in SIGNALS for b in batches)


def robot_tabs(batches: Sequence[Batch]) -> bool | tuple[str, ...]:
    """The ``robot`` of the file's blueprint: the joints whose signals the batches hold, in
    order of appearance (a view per joint), else whether they hold signals at all."""
    joints = tuple(dict.fromkeys(b.joint for b in batches if b.quantity in SIGNALS and b.joint))
    return joints or has_signals(batches)


def send_batches(rec: rr.RecordingStream, batches: Sequence[Batch], infos: Sequence[InfoBatch]) -> None:
    """Log column batches and info batches to ``rec``: per entity one static chunk (series
    names, colours, cases; the waypoints as points, the other series as lines) and one chunk
    of samples."""
    for b in batches:
        meta = {"case_id": b.case_ids}
        if b.kind == "trace":
            meta.update(first=b.first, count=b.count)
        style = (rr.SeriesPoints(colors=b.colors, names=b.names, markers="circle",
                                 marker_sizes=np.full(len(b.names), _WAYPOINT_SIZE))
                 if b.kind == "waypoints" else rr.SeriesLines(colors=b.colors, names=b.names))
        rec.log(b.entity, style, rr.AnyValues(**meta), static=True, strict=True)
        index = (rr.TimeColumn("iteration", sequence=b.index) if b.kind == "trace"
                 else rr.TimeColumn("time", duration=b.index.astype("timedelta64[ns]")))
        rr.send_columns(b.entity, indexes=[index], columns=rr.Scalars.columns(scalars=b.values),
                        recording=rec, strict=True)
    for info in infos:
        # The same case list on both timelines, for the text-log views of both tabs.
        k = len(info.case_ids)
        rec.log(info.entity, rr.TextDocument(info.document, media_type="text/markdown"),
                rr.AnyValues(case_id=info.case_ids), static=True, strict=True)
        rr.send_columns(info.entity,
                        indexes=[rr.TimeColumn("time", duration=np.zeros(k, "timedelta64[ns]")),
                                 rr.TimeColumn("iteration", sequence=np.zeros(k, np.int64))],
                        columns=rr.TextLog.columns(text=info.lines), recording=rec, strict=True)


def recordable_cases(cases: Sequence[CaseRecording]) -> tuple[list, list, dict[str, str]]:
    """``(cases, checked, problems)``: the cases :func:`write_chunk_recording` takes, their
    checked contents (its ``checked``), and why each other case is refused (one line by case
    id): every case checked once.  Of a :class:`CaseBlock`: the block of the recordable cases
    (twice: it is its own checked contents)."""
    if isinstance(cases, CaseBlock):
        return _recordable_block(cases)
    kept, checked, problems = [], [], {}
    for case in cases:
        try:
            checked.append(_checked_case(case))
        except (TypeError, ValueError) as err:
            problems[str(getattr(case, "case_id", "?"))] = str(err)
            continue
        kept.append(case)
    return kept, checked, problems


def _recordable_block(block: CaseBlock) -> tuple[CaseBlock, CaseBlock, dict[str, str]]:
    """:func:`recordable_cases` of a block: ``(the recordable cases, the same as checked,
    problems)``, the
    same cases and messages as of its :meth:`~CaseBlock.cases`.  The arrays are checked whole
    (their shapes once, every case's times in one pass); a case that fails is checked alone
    for its message."""
    N = len(block)
    for method, (t, Y) in block.profiles.items():
        path_part(method, "method")
        if not (isinstance(t, np.ndarray) and isinstance(Y, np.ndarray) and t.dtype == np.float64
                and Y.dtype == np.float64 and t.ndim == 2 and Y.ndim == 3 and t.shape[0] == N
                and Y.shape[1:] == t.shape and 1 <= Y.shape[0] <= len(DERIVATIVES)):
            raise ValueError(f"block profile {method!r}: t must be float64 (N, M) and Y float64 "
                             f"(rows <= {len(DERIVATIVES)}, N, M) for N = {N} cases")
    suspect = np.zeros(N, bool)
    for j, case_id in enumerate(block.case_ids):
        try:
            path_part(case_id, "case_id")
        except ValueError:
            suspect[j] = True
    for method, (t, _) in block.profiles.items():
        suspect |= block.recorded(method) & ~_times_ok(t)
    if block.waypoints is not None:
        t_w, q_w = block.waypoints
        if not (t_w.shape == q_w.shape and t_w.ndim == 2 and t_w.shape[0] == N):
            raise ValueError(f"block waypoints: t and q must have shape (N, W) for N = {N} cases")
        suspect |= ~_times_ok(np.where(np.isfinite(q_w), t_w, 0.0))
    problems = {}
    if suspect.any():
        cases = block.subset(suspect).cases()
        for case in cases:
            problem = recording_problem(case)
            if problem is not None:
                problems[str(case.case_id)] = problem
        bad = set(problems)
        suspect = np.array([c in bad for c in block.case_ids], bool)
    kept = block.subset(~suspect)
    return kept, kept, problems


def _times_ok(t: np.ndarray) -> np.ndarray:
    """``(N,)``: every time of the row finite and within :data:`MAX_TIME` (the check of
    :func:`_checked_series`, one row per case)."""
    with np.errstate(invalid="ignore"):
        return (np.abs(t) <= MAX_TIME).all(axis=1) if t.shape[1] else np.ones(t.shape[0], bool)


def recording_problem(case: CaseRecording) -> str | None:
    """Why :func:`write_chunk_recording` would refuse ``case`` (one line), or None if it is
    recordable: the same checks, without writing anything."""
    try:
        _checked_case(case)
    except (TypeError, ValueError) as err:
        return str(err)
    return None


def _checked_case(case: CaseRecording) -> tuple[dict, dict | None, dict, tuple | None]:
    """The case's profiles ``{method: (t, Y)}``, trace columns, signals ``{quantity:
    {method: (t, y)}}`` and waypoints ``(t, q)``, checked and as float64 (non-finite samples are
    made NaN with the file's batches, :mod:`.batches`; trace columns here)."""
    if not isinstance(case, CaseRecording):
        raise TypeError(f"cases must be CaseRecording objects, got {type(case).__name__}")
    path_part(case.case_id, "case_id")
    profiles = {}
    for method, profile in case.profiles.items():
        path_part(method, "method")
        profiles[method] = _checked_series(case.case_id, method, profile)
    trace = None if case.trace is None else _checked_trace(case.case_id, case.trace)
    signals: dict[str, dict] = {}
    for quantity, methods in case.signals.items():
        if quantity not in SIGNALS:
            raise ValueError(f"case {case.case_id!r}: signal {quantity!r} is not one of "
                             f"{', '.join(SIGNALS)}")
        for method, series in methods.items():
            path_part(method, "method")
            t, y = _checked_series(case.case_id, f"{method}, {quantity}", series)
            if y.shape[0] != 1:
                raise ValueError(f"case {case.case_id!r}, method {method!r}, {quantity}: y must "
                                 f"have shape ({t.size},), got {y.shape}")
            signals.setdefault(quantity, {})[method] = (t, y[0])
    if case.arm is not None:
        checked_arm(case.case_id, case.arm)
    waypoints = None
    if case.waypoints is not None:
        t, q = _checked_series(case.case_id, WAYPOINTS, case.waypoints)
        if q.shape[0] != 1 or not np.isfinite(q).all():
            raise ValueError(f"case {case.case_id!r}, waypoints: q must be {t.size} finite "
                             f"positions, got shape {q.shape}")
        waypoints = (t, q[0])
    return profiles, trace, signals, waypoints


# --------------------------------------------------------------------------------------------
# Validation: everything is checked (and converted) before a file is opened


def _checked_series(case_id: str, method: str, profile: object) -> tuple[np.ndarray, np.ndarray]:
    """``(t, Y)`` as float64, ``Y`` of shape ``(rows, M)``, checked: shapes, and times finite
    and within :data:`MAX_TIME` (one ``max |t|`` for both, non-finite telling the causes apart
    only on failure); ``Y`` as given."""
    try:
        t, y = profile  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ValueError(f"{_where(case_id, method)}: profile must be a pair (t, Y)") from None
    try:
        t = np.asarray(t, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{_where(case_id, method)}: t and Y must hold numbers") from None
    if t.ndim != 1:
        raise ValueError(f"{_where(case_id, method)}: t must have shape (M,), got {t.shape}")
    if y.ndim == 1:
        y = y[np.newaxis]
    if y.ndim != 2 or not 1 <= y.shape[0] <= len(DERIVATIVES) or y.shape[1] != t.shape[0]:
        raise ValueError(f"{_where(case_id, method)}: Y must have shape (4, {t.shape[0]}), "
                         f"got {y.shape}")
    peak = np.abs(t).max() if t.size else 0.0
    if not peak <= MAX_TIME:  # NaN (a NaN time) fails too
        if not np.isfinite(t).all():
            raise ValueError(f"{_where(case_id, method)}: t has non-finite values")
        raise ValueError(f"{_where(case_id, method)}: t = {peak:.6g} s is beyond what a recording "
                         f"holds (|t| <= {MAX_TIME:.6g} s: times are int64 nanoseconds)")
    return t, y


def _where(case_id: str, method: str) -> str:
    """The subject of a check's message (made only when a check fails)."""
    return f"case {case_id!r}, method {method!r}"


def _checked_trace(case_id: str, trace: pd.DataFrame) -> dict[str, np.ndarray]:
    """The trace's columns (:func:`pipeline.recording.entities.trace_columns`, one via point or
    ``k`` of them) and ``log10_abs_residual`` (per via point), in order, checked."""
    k = trace_via_count(trace.columns)
    names = trace_columns(k)
    missing = [c for c in names if c not in trace.columns]
    if missing:
        raise ValueError(f"case {case_id!r}: trace lacks columns {missing}")
    try:
        i = pd.to_numeric(trace["i"]).to_numpy(dtype=np.float64, na_value=np.nan)
    except (TypeError, ValueError):
        raise ValueError(f"case {case_id!r}: trace column 'i' must hold integers") from None
    if not (np.isfinite(i).all() and np.array_equal(i, np.round(i))
            and (i.size == 0 or np.abs(i).max() <= _MAX_ITERATION)):
        raise ValueError(f"case {case_id!r}: trace column 'i' must hold integers")
    if i.size and not np.array_equal(np.diff(i), np.ones(i.size - 1)):
        raise ValueError(f"case {case_id!r}: trace column 'i' must hold consecutive integers "
                         "(iterations i0, i0 + 1, ...)")
    columns = {"i": i.astype(np.int64)}
    for name in names[1:]:
        try:
            columns[name] = trace[name].to_numpy(dtype=np.float64, na_value=np.nan)
        except (TypeError, ValueError):
            raise ValueError(f"case {case_id!r}: trace column {name!r} must hold numbers") from None
    with np.errstate(divide="ignore", invalid="ignore"):
        for name in [c for c in names if c.startswith("residual")]:
            columns["log10_abs_" + name] = np.log10(np.abs(columns[name]))
    return {k: v if k == "i" else finite_or_nan(v) for k, v in columns.items()}
