"""The requested baselines on a solved group of cases: their results-table columns (duration,
ratio, status, extras, trajectory metrics) and the profiles to record, for any registry entry."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..core.metrics import METRICS, trajectory_metrics
from ..errors import one_line
from .case import BaselineCase
from .registry import BASELINES, Method
from .result import BaselineResult, evaluate_many

__all__ = ["baseline_columns", "nan_metrics"]


def nan_metrics(N: int) -> dict:
    """:data:`pipeline.core.metrics.METRICS` of ``N`` cases without a trajectory (continuity ``"-"``)."""
    return {k: np.full(N, "-", dtype=object) if k == "continuity" else np.full(N, np.nan)
            for k in METRICS}


def _metrics(results: Sequence[BaselineResult], rows: pd.DataFrame, idx: list[int]) -> dict:
    """Trajectory metrics of the results ``idx`` (all at once), their knots' jumps seen: a
    motion whose acceleration jumps has an unbounded jerk (``j_peak``, ``jerk_cost`` inf,
    continuity C1), one whose velocity jumps an unbounded acceleration as well (C0)."""
    sub = [results[i] for i in idx]
    via = rows["via"].to_numpy(float)[idx]
    return trajectory_metrics(lambda t, side: evaluate_many(sub, t, side), [r.via_time for r in sub],
                              [r.duration for r in sub], rows["q0"].to_numpy(float)[idx], via,
                              rows["final"].to_numpy(float)[idx], knots=_knots(sub))


def _knots(results: Sequence[BaselineResult]) -> np.ndarray:
    """Every result's :attr:`~pipeline.baselines.result.BaselineResult.knots`, NaN-padded (N, K)."""
    K = max((r.knots.size for r in results), default=0)
    out = np.full((len(results), K), np.nan)
    for i, r in enumerate(results):
        out[i, :r.knots.size] = r.knots
    return out


def _method_columns(method: Method, results: Sequence[BaselineResult], rows: pd.DataFrame,
                    record: bool):
    """One method's columns and per-case recorded profiles ``(t, Y)`` (None: not recorded)."""
    n, N = method.name, len(results)
    status = np.array([r.status for r in results], dtype=object)
    duration = np.array([r.duration if r.ok else np.nan for r in results], float)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = rows["t_s"].to_numpy(float) / duration if method.ratio is None else \
            np.array([method.ratio(r) if r.ok else np.nan for r in results], float)
    cols = {f"{n}_duration": duration, f"{n}_ratio": ratio, f"{n}_status": status}
    for c in method.columns:
        values = [r.extras.get(c, np.nan) for r in results]
        text = any(isinstance(v, str) for v in values)
        cols[f"{n}_{c}"] = np.array([v if isinstance(v, str) else "" for v in values], object) \
            if text else np.array([float(v) for v in values])
    profiles: list = [None] * N
    if not method.profile:
        return cols, profiles
    mets = nan_metrics(N)
    ok = [i for i, r in enumerate(results) if r.ok]
    try:
        parts = [(ok, _metrics(results, rows, ok))] if ok else []
    except Exception:  # find the failing cases: one by one
        parts = []
        for i in ok:
            try:
                parts.append(([i], _metrics(results, rows, [i])))
            except Exception as err:  # a baseline failure is a status on its row, never fatal
                status[i] = f"error: {one_line(err)}"
    for idx, m in parts:
        for k in METRICS:
            mets[k][idx] = m[k]
        if record:
            for i in idx:
                t = results[i].sample_times(int(rows["samples"].iloc[i]))
                profiles[i] = (t, results[i].evaluate(t))
    if "via_0" in rows:  # k > 1 via points: the one-via splits and overshoot do not apply
        for k in _ONE_VIA_METRICS:
            mets[k] = np.full(N, np.nan)
    cols.update({f"{n}_{k}": np.asarray(v) for k, v in mets.items()})
    return cols, profiles


#: Metrics of a baseline that assume one via point (a split at t_v, overshoot between q0, via and
#: S_f): NaN for a study with several via points, whose rows carry ``via_0, via_1, ...``.
_ONE_VIA_METRICS = tuple(k for k in METRICS if k.endswith(("_1", "_2")) or k.startswith("overshoot"))


def baseline_columns(cases: Sequence[BaselineCase], rows: pd.DataFrame, baselines, record: bool):
    """The registry's baselines named in ``baselines`` on the ``cases`` of a group (``rows``):
    ``(columns, {name: per-case profiles})``, in legend order."""
    cols, profiles = {}, {}
    for name, method in BASELINES.items():
        if name in baselines:
            c, profiles[name] = _method_columns(method, method.results(cases), rows, record)
            cols.update(c)
    return cols, profiles
