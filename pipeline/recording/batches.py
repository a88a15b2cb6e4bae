"""Column batches: the k series of one entity, as written, read back and cut to a subset.

A :class:`Batch` is what one series entity holds (:mod:`.entities` has the layout): the index
column of its rows and an ``(rows, k)`` array, column ``j`` the series of case ``case_ids[j]``
on rows ``first[j] : first[j] + count[j]`` (NaN elsewhere: traces of different lengths share a
batch).  An :class:`InfoBatch` holds a file's info texts.  The writer makes them from cases
(:func:`profile_batches`, :func:`signal_batches`, :func:`trace_batches`,
:func:`waypoint_batches`, :func:`info_batch`), the reader rebuilds them
from a file, and :func:`subset` keeps some cases of one, so that a subset file has the same
layout as a run's files.

Profile and signal values are rounded to float32 (24-bit significand, 6e-8 relative: far below a pixel
of any plot) and stored as Rerun's float64 scalars, where the zero low bits compress (LZ4):
about 5 bytes a sample instead of 8.  Traces keep float64 (a converging ``S_v`` differs in its
last digits).  The results tables keep every value in float64.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from .entities import (
    DERIVATIVES,
    TRACE_METHOD,
    WAYPOINTS,
    CaseBlock,
    CaseRecording,
    case_shades,
    info_entity,
    info_texts,
    legend_method,
    profile_entity,
    series_colors,
    series_name,
    series_texts,
    split_quantity,
    trace_entity,
)

__all__ = ["Batch", "InfoBatch", "profile_batches", "block_batches", "signal_batches", "trace_batches",
           "waypoint_batches", "info_batch", "subset", "subset_info", "float32_values",
           "finite_or_nan"]

#: Traces whose lengths are within this factor share a batch (bounds the NaN padding).
_TRACE_LENGTH_FACTOR = 2


@dataclass
class Batch:
    """k series of one entity.

    Attributes
    ----------
    kind : {"profile", "waypoints", "trace"}
        On timeline ``time`` (profiles, a robot's signals and the waypoints, drawn as points) or
        ``iteration`` (traces).
    quantity : str
        A derivative or a signal (profiles), or a trace quantity.
    method : str
        The method (traces: :data:`TRACE_METHOD`).
    key : str
        The batch's name in its entity path (its first case id).
    index : numpy.ndarray
        ``(rows,)`` int64: nanoseconds on timeline ``time`` (profiles), iteration numbers on
        ``iteration`` (traces).
    values : numpy.ndarray
        ``(rows, k)`` float64.
    case_ids, names : list of str
        Each series' case and legend name.
    colors : numpy.ndarray
        ``(k, 3)`` uint8, each series' colour.
    first, count : numpy.ndarray
        ``(k,)`` int64: the rows of each series.
    joint : str
        A robot's profiles, waypoints and signals: the joint whose series these are
        (``/<quantity>/<joint>/<method>/<batch>``, one view per joint); ``""`` otherwise.
    """

    kind: str
    quantity: str
    method: str
    key: str
    index: np.ndarray
    values: np.ndarray
    case_ids: list[str]
    names: list[str]
    colors: np.ndarray
    first: np.ndarray
    count: np.ndarray
    joint: str = ""

    @property
    def timeline(self) -> str:
        return "iteration" if self.kind == "trace" else "time"

    @property
    def entity(self) -> str:
        if self.kind == "trace":
            return trace_entity(self.quantity, self.key)
        return profile_entity(self.quantity, self.method, self.key, self.joint)


@dataclass
class InfoBatch:
    """A file's info texts: per case its line in the case list and its row of one markdown
    table (``head``: the title, the header row and the separator)."""

    key: str
    case_ids: list[str]
    lines: list[str]
    head: str
    rows: list[str]

    @property
    def entity(self) -> str:
        return info_entity(self.key)

    @property
    def document(self) -> str:
        return "\n".join([self.head, *self.rows]) + "\n"


def _table_row(cells: Iterable[str]) -> str:
    return "| " + " | ".join(cells) + " |"


#: Largest finite float32, as float64.
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def float32_values(values: np.ndarray) -> np.ndarray:
    """``values`` rounded to float32, as float64; a finite value beyond float32's range keeps
    its float64 value (it would round to infinity)."""
    with np.errstate(over="ignore"):  # beyond float32's range: kept below
        rounded = values.astype(np.float32).astype(np.float64)
    if not _beyond_float32(values):
        return rounded
    overflow = np.isinf(rounded) & np.isfinite(values)
    return np.where(overflow, values, rounded) if overflow.any() else rounded


def _beyond_float32(values: np.ndarray) -> bool:
    """Whether a value's magnitude exceeds float32's largest (infinities do; NaN is ignored):
    two reductions without temporary arrays."""
    return bool(values.size) and not (np.fmax.reduce(values, axis=None) <= _FLOAT32_MAX
                                      and np.fmin.reduce(values, axis=None) >= -_FLOAT32_MAX)


def finite_or_nan(values: np.ndarray) -> np.ndarray:
    """Float64 ``values`` with every non-finite value as NaN (the array itself if all finite):
    what a recording holds of them (the viewer draws a gap)."""
    finite = np.isfinite(values)
    return values if finite.all() else np.where(finite, values, np.nan)


def _recorded(values: np.ndarray) -> np.ndarray:
    """Profile or signal samples as recorded: non-finite as NaN, rounded to float32 (in place:
    ``values`` is a new stack of the cases' samples, a few megabytes)."""
    finite = np.isfinite(values)
    if not finite.all():
        np.copyto(values, np.nan, where=~finite)
    if not _beyond_float32(values):
        values[...] = values.astype(np.float32)
        return values
    return float32_values(values)


def _nanoseconds(t: np.ndarray) -> np.ndarray:
    """Seconds as Rerun stores them on a duration timeline: int64 ns, truncated."""
    return (t * 1e9).astype("timedelta64[ns]").astype(np.int64)


def _shades(cases: Sequence[CaseRecording]) -> np.ndarray:
    return case_shades(len(cases), cases[0].case_id if cases else "")


def _group_by_times(items) -> dict[tuple, tuple[np.ndarray, list]]:
    """``(key, j, t, y)`` items grouped by key and sample times to the nanosecond (what the
    recording holds): ``{(key, ns bytes): (ns, [(j, y), ...])}``, in order of appearance."""
    items = list(items)
    groups: dict[tuple, tuple[np.ndarray, list]] = {}
    for (key, j, _, y), ns in zip(items, _nanoseconds_each([t for _, _, t, _ in items]), strict=True):
        groups.setdefault((key, ns.tobytes()), (ns, []))[1].append((j, y))
    return groups


def _nanoseconds_each(ts: list[np.ndarray]) -> list[np.ndarray]:
    """:func:`_nanoseconds` of each array: computed on a stack of the arrays of each length,
    not one array at a time."""
    by_size: dict[int, list[int]] = {}
    for k, t in enumerate(ts):
        by_size.setdefault(t.size, []).append(k)
    out: list = [None] * len(ts)
    for ks in by_size.values():
        for k, ns in zip(ks, _nanoseconds(np.stack([ts[k] for k in ks])), strict=True):
            out[k] = ns
    return out


def _series_of(cases, shades, method, members, *, signal: bool = False
               ) -> tuple[list[str], list[str], np.ndarray]:
    """Case ids, legend names and colours of the series of ``method`` for cases ``members``
    (a robot joint's method named by what it is: :func:`legend_method`)."""
    ids = [cases[j].case_id for j in members]
    names = [series_name(legend_method(method, cases[j].joint, signal=signal), cases[j].case_id,
                         cases[j].info) for j in members]
    return ids, names, series_colors(method, shades[members])


def profile_batches(cases: Sequence[CaseRecording], profiles: Sequence[dict]) -> list[Batch]:
    """One batch per method, derivative and set of sample times.

    ``profiles[j]`` is case ``j``'s checked ``{method: (t, Y)}`` (``Y`` float64; non-finite
    values are recorded as NaN).  Cases join a batch when their times are equal to the
    nanosecond (what the recording holds) and their profiles have as many derivatives.
    """
    shades = _shades(cases)
    items = [((cases[j].joint or "", method, y.shape[0]), j, t, y)
             for j, profs in enumerate(profiles) for method, (t, y) in profs.items()]
    out = []
    for ((joint, method, _), _), (index, cols) in _group_by_times(items).items():
        members = [j for j, _ in cols]
        out += _profile_group(method, index, np.stack([y for _, y in cols], axis=2),
                              *_series_of(cases, shades, method, members), joint=joint)
    return out


def _profile_group(method, index, stacked, ids, names, colors, *, joint: str = "") -> list[Batch]:
    """The batches of one method's profiles on one set of times (of one robot joint's cases
    with ``joint``): ``stacked`` ``(rows, M, k)``, a new array (recorded in place,
    :func:`_recorded`), a batch per derivative."""
    stacked = _recorded(stacked)
    k = len(ids)
    return [Batch("profile", DERIVATIVES[d], method, ids[0], index, stacked[d], ids, names,
                  colors, np.zeros(k, np.int64), np.full(k, index.size, np.int64), joint)
            for d in range(stacked.shape[0])]


def block_batches(block: CaseBlock) -> list[Batch]:
    """:func:`profile_batches` and :func:`waypoint_batches` of a checked :class:`CaseBlock`:
    the batches of its :meth:`~CaseBlock.cases`, in the same order, from whole arrays."""
    shades = case_shades(len(block), block.case_ids[0] if len(block) else "")
    texts = series_texts(block)
    groups = []  # (first case, method's place, method, index, members)
    for place, (method, (t, _)) in enumerate(block.profiles.items()):
        rows = np.flatnonzero(block.recorded(method))
        ns = _nanoseconds(t[rows])
        for index, members in _rows_by_times(ns, rows).values():
            groups.append((members[0], place, method, index, members))
    out = []
    for _, _, method, index, members in sorted(groups, key=lambda g: g[:2]):
        # (rows, M, k): a gather along the last axis where Y is time-major (the compiled
        # profiles, kernels.sampled), one transposing copy otherwise
        columns = block.profiles[method][1].transpose(0, 2, 1).take(members, axis=2)
        out += _profile_group(method, index, np.ascontiguousarray(columns),
                              *_block_series(block, texts, shades, method, members))
    if block.waypoints is None:
        return out
    t_w, q_w = block.waypoints
    known = np.isfinite(q_w)
    whole = known.all(axis=1)
    ns = _nanoseconds(np.where(known, t_w, 0.0))  # an unknown waypoint's time is not recorded
    keyed: dict[bytes, tuple[np.ndarray, list[int]]] = {}
    for j in range(len(block)):
        times = ns[j] if whole[j] else ns[j][known[j]]
        keyed.setdefault(times.tobytes(), (times, []))[1].append(j)
    for index, members in keyed.values():
        q = np.stack([q_w[j] if whole[j] else q_w[j][known[j]] for j in members], axis=1)
        out.append(_waypoint_batch(index, q, *_block_series(block, texts, shades, WAYPOINTS,
                                                             members)))
    return out


def _rows_by_times(ns: np.ndarray, rows: np.ndarray) -> dict[bytes, tuple[np.ndarray, list[int]]]:
    """Rows ``rows`` of the nanosecond times ``ns`` (one row each) grouped by equal times, in
    order of appearance: ``{bytes: (times, [row, ...])}``."""
    groups: dict[bytes, tuple[np.ndarray, list[int]]] = {}
    for r, times in zip(rows.tolist(), ns, strict=True):
        groups.setdefault(times.tobytes(), (times, []))[1].append(r)
    return groups


def _block_series(block, texts, shades, method, members):
    """:func:`_series_of` in a block (``texts``: its series texts)."""
    return ([block.case_ids[j] for j in members], [f"{method} {texts[j]}" for j in members],
            series_colors(method, shades[members]))


def signal_batches(cases: Sequence[CaseRecording], signals: Sequence[dict]) -> list[Batch]:
    """One batch per signal (:data:`pipeline.recording.entities.SIGNALS`), joint, method and set
    of sample times (a robot joint's: a series per motion, in that joint's view; cases without
    a joint: one batch of all of them), float32 as profiles.

    ``signals[j]`` is case ``j``'s checked ``{quantity: {method: (t, y)}}``.
    """
    shades = _shades(cases)
    items = [((quantity, cases[j].joint or "", method), j, t, y) for j, sig in enumerate(signals)
             for quantity, methods in sig.items() for method, (t, y) in methods.items()]
    out = []
    for ((quantity, joint, method), _), (index, cols) in _group_by_times(items).items():
        members = [j for j, _ in cols]
        ids, names, colors = _series_of(cases, shades, method, members, signal=True)
        k = len(members)
        out.append(Batch("profile", quantity, method, ids[0], index,
                         _recorded(np.stack([y for _, y in cols], axis=1)), ids, names,
                         colors, np.zeros(k, np.int64), np.full(k, index.size, np.int64),
                         joint))
    return out


def trace_batches(cases: Sequence[CaseRecording], traces: Sequence[dict | None]) -> list[Batch]:
    """One batch per trace quantity for the traces of one layout (one via point, or ``k``:
    a series per via point of ``S_v[j]``, ``zeta_v[j]``, ...) and about the same length
    (within a factor 2), on the union of their iterations; each series is NaN outside its own
    rows.

    ``traces[j]`` is case ``j``'s checked trace columns (``i`` consecutive int64, then its
    quantities in order) or None.
    """
    shades = _shades(cases)
    groups: dict[tuple, list[int]] = {}
    for j, tr in enumerate(traces):
        if tr is not None:
            length = int(np.log2(max(tr["i"].size, 1)) // np.log2(_TRACE_LENGTH_FACTOR))
            groups.setdefault((tuple(tr), length), []).append(j)
    out = []
    for (quantities, _), members in groups.items():
        starts = np.array([traces[j]["i"][0] if traces[j]["i"].size else 0 for j in members])
        count = np.array([traces[j]["i"].size for j in members], dtype=np.int64)
        lo, hi = int(starts.min()), int((starts + count).max())
        index = np.arange(lo, hi, dtype=np.int64)
        first = (starts - lo).astype(np.int64)
        ids = [cases[j].case_id for j in members]
        names = [series_name(TRACE_METHOD, cases[j].case_id, cases[j].info) for j in members]
        colors = series_colors(TRACE_METHOD, shades[members])
        for quantity in quantities[1:]:
            values = np.full((index.size, len(members)), np.nan)
            for col, j in enumerate(members):
                values[first[col]:first[col] + count[col], col] = traces[j][quantity]
            # via point j's series share a view with the others': the name says which
            named = names if split_quantity(quantity)[1] is None else [f"{n} ({quantity})" for n in names]
            out.append(Batch("trace", quantity, TRACE_METHOD, ids[0], index, values, ids, named,
                             colors, first, count))
    return out


def waypoint_batches(cases: Sequence[CaseRecording],
                     waypoints: Sequence[tuple[np.ndarray, np.ndarray] | None]) -> list[Batch]:
    """One batch of the cases' waypoints (:data:`WAYPOINTS`, quantity ``position``) per set of
    waypoint times, float64 (a waypoint is an exact input, and there are few).

    ``waypoints[j]`` is case ``j``'s checked ``(t, q)`` or None.
    """
    shades = _shades(cases)
    items = [(cases[j].joint or "", j, *wp) for j, wp in enumerate(waypoints) if wp is not None]
    return [_waypoint_batch(index, np.stack([q for _, q in cols], axis=1),
                            *_series_of(cases, shades, WAYPOINTS, [j for j, _ in cols]),
                            joint=joint)
            for (joint, _), (index, cols) in _group_by_times(items).items()]


def _waypoint_batch(index, q, ids, names, colors, *, joint: str = "") -> Batch:
    """The batch of waypoints ``q`` ``(W, k)`` at the times ``index`` (of one robot joint's
    cases with ``joint``)."""
    k = len(ids)
    return Batch("waypoints", "position", WAYPOINTS, ids[0], index, q, ids, names, colors,
                 np.zeros(k, np.int64), np.full(k, index.size, np.int64), joint)


def info_batch(cases: Sequence[CaseRecording] | CaseBlock) -> InfoBatch | None:
    """The file's info texts (:func:`pipeline.recording.entities.info_cells`, made for all cases
    at once by :func:`~pipeline.recording.entities.info_texts`), or None without cases: the
    table's columns are the case id and every info key, in order of appearance."""
    if not len(cases):
        return None
    lines, columns = info_texts(cases)
    head = "\n".join(["### cases", "", _table_row(["case", *columns]),
                      _table_row(["---"] * (len(columns) + 1))])
    ids = cases.case_ids if isinstance(cases, CaseBlock) else [c.case_id for c in cases]
    rows = [_table_row((f"`{c}`", *cells))
            for c, cells in zip(ids, zip(*columns.values(), strict=True), strict=True)]
    return InfoBatch(ids[0], list(ids), lines, head, rows)


def _subset_key(kept: list[str]) -> str:
    """The name of a cut batch: a new one (a whole batch keeps its own), so that a subset file
    opened next to the run's files never shares an entity with other series."""
    return f"{kept[0]}~{zlib.crc32(chr(10).join(kept).encode()):08x}"


def subset(batch: Batch, case_ids: Iterable[str]) -> Batch | None:
    """The series of the given cases (rows none of them uses dropped), or None."""
    wanted = set(case_ids)
    cols = [j for j, c in enumerate(batch.case_ids) if c in wanted]
    if not cols:
        return None
    if len(cols) == len(batch.case_ids):
        return batch
    first, count = batch.first[cols], batch.count[cols]
    lo, hi = int(first.min()), int((first + count).max())
    kept = [batch.case_ids[j] for j in cols]
    return replace(batch, key=_subset_key(kept), index=batch.index[lo:hi],
                   values=batch.values[lo:hi][:, cols], case_ids=kept,
                   names=[batch.names[j] for j in cols], colors=batch.colors[cols],
                   first=first - lo, count=count)


def subset_info(info: InfoBatch, case_ids: Iterable[str]) -> InfoBatch | None:
    """The info texts of the given cases, or None."""
    wanted = set(case_ids)
    cols = [j for j, c in enumerate(info.case_ids) if c in wanted]
    if not cols:
        return None
    if len(cols) == len(info.case_ids):
        return info
    kept = [info.case_ids[j] for j in cols]
    return InfoBatch(_subset_key(kept), kept, [info.lines[j] for j in cols], info.head,
                     [info.rows[j] for j in cols])
