"""Verdicts: where the homotopy is worse than a motion through the same waypoints at the same
times (Williams' polynomial, the minimum-jerk spline), on overshoot and peak |v|, |a|, |j|, and
by what factor, in words a reader cannot miss.

Both the report (its summary and each case's row) and the run's last line on the command line
say the same, from the results table alone: the homotopy's metric columns against the
baseline's ``<name>_<metric>``, where both are solved (the homotopy's status exact or
converged, the baseline's trusted).  With several via points the baselines have no per-segment
overshoot: both methods are compared on the excursion beyond the waypoints' range instead.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .baselines.result import TRUSTED
from .rundir import read_manifest, read_results
from .study.vias import via_count

__all__ = ["SAME_TIMES", "COMPARED", "WORSE", "factors", "case_verdicts", "run_verdict",
           "factor_text", "compared_rows", "run_lines"]

#: Baselines through the same waypoints at the same times as the homotopy, and how a sentence
#: names them.
SAME_TIMES = {"williams": "Williams' polynomial", "min_jerk": "the minimum-jerk spline"}
#: The metrics compared: (column, the verdict's name, unit).
COMPARED = (("overshoot", "overshoot", "deg"), ("v_peak", "|v|", "deg/s"),
            ("a_peak", "|a|", "deg/s²"), ("j_peak", "|j|", "deg/s³"))
#: The homotopy is worse where its metric exceeds the baseline's by more than this factor
#: (1 %: beyond the metrics' sampling and rounding).
WORSE = 1.01
#: An overshoot at most this fraction of the waypoints' span counts as none.
NOISE = 1e-6
_OK = ("exact", "converged")


def _waypoints(df: pd.DataFrame) -> np.ndarray:
    """Every row's waypoints ``(N, k + 2)``: q0, the via points, S_f."""
    k = via_count(df.columns)
    vias = [f"via_{j}" for j in range(k)] if k else ["via"]
    cols = ["q0", *vias, "final"]
    return np.stack([df[c].to_numpy(float) for c in cols], axis=1)


def _excursion(df: pd.DataFrame, prefix: str, span: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """How far a method's motion leaves the waypoints' range ``[lo, hi]`` (deg)."""
    lo, hi = span
    q_max, q_min = (df[f"{prefix}{c}"].to_numpy(float) for c in ("q_max", "q_min"))
    return np.maximum(0.0, np.maximum(q_max - hi, lo - q_min))


def _values(df: pd.DataFrame, prefix: str, metric: str, multi: bool, span) -> np.ndarray:
    if metric == "overshoot" and multi:
        return _excursion(df, prefix, span)
    col = f"{prefix}{metric}"
    return df[col].to_numpy(float) if col in df else np.full(len(df), np.nan)


def factors(df: pd.DataFrame, baseline: str) -> pd.DataFrame:
    """Per row and compared metric the factor ``homotopy / baseline`` where the homotopy is
    worse (above :data:`WORSE`; ``inf`` where the baseline has none of it or the homotopy's
    peak is unbounded), NaN where it is not worse or either method is unsolved; and the two
    values, as columns ``<metric>``, ``<metric>_homotopy``, ``<metric>_baseline``."""
    out = pd.DataFrame(index=df.index)
    if f"{baseline}_status" not in df:
        return out
    solved = (df["status"].isin(_OK) & df[f"{baseline}_status"].astype(str).isin(TRUSTED))
    solved = solved.to_numpy()
    wp = _waypoints(df)
    span = (np.nanmin(wp, axis=1), np.nanmax(wp, axis=1))
    tiny = NOISE * np.maximum(span[1] - span[0], 1e-300)
    multi = via_count(df.columns) > 0
    for metric, _, _ in COMPARED:
        h = _values(df, "", metric, multi, span)
        b = _values(df, f"{baseline}_", metric, multi, span)
        with np.errstate(invalid="ignore", divide="ignore"):
            none = b <= (tiny if metric == "overshoot" else 0.0)
            f = np.where(none, np.where(h > tiny, np.inf, np.nan), h / b)
            f = np.where(np.isinf(h) & np.isfinite(b), np.inf, f)
            worse = solved & np.isfinite(b) & (f > WORSE)
        out[metric] = np.where(worse, f, np.nan)
        out[f"{metric}_homotopy"] = h
        out[f"{metric}_baseline"] = b
    return out


def factor_text(f: float, h: float, name: str, unit: str, up_to: bool = False) -> str:
    """One metric of a verdict: ``"|j| 13x"``, ``"|j| unbounded"`` or ``"overshoot 138 deg vs
    none"`` (``up_to``: ``"|j| up to 13x"``)."""
    if np.isinf(h):
        return f"{name} unbounded"
    lead = f"{name} up to" if up_to else name
    if np.isinf(f):
        return f"{lead} {h:.3g} {unit} vs none"
    return f"{lead} {f:.3g}x" if f < 10 else f"{lead} {f:.0f}x"


def case_verdicts(df: pd.DataFrame, baselines) -> pd.Series:
    """Each row's verdict, e.g. ``"worse than Williams: |j| 13x, overshoot 5.2x"``; ``""``
    where the homotopy is worse than none of ``baselines`` (those of :data:`SAME_TIMES` that
    ran)."""
    parts = pd.Series([[] for _ in range(len(df))], index=df.index, dtype=object)
    for b in (b for b in SAME_TIMES if b in baselines):
        f = factors(df, b)
        if f.empty:
            continue
        for i in df.index:
            items = [factor_text(f.at[i, m], f.at[i, f"{m}_homotopy"], name, unit)
                     for m, name, unit in _by_factor(f, i)]
            if items:
                parts[i].append(f"worse than {_short(b)}: " + ", ".join(items))
    return parts.map("; ".join)


def _by_factor(f: pd.DataFrame, i) -> list[tuple[str, str, str]]:
    """The compared metrics the row is worse on, the largest factor first."""
    worse = [(m, name, unit) for m, name, unit in COMPARED if not np.isnan(f.at[i, m])]
    return sorted(worse, key=lambda c: -f.at[i, c[0]])


def _short(baseline: str) -> str:
    return {"williams": "Williams", "min_jerk": "min-jerk"}.get(baseline, baseline)


def _cases(n: int) -> str:
    return f"{n} case" if n == 1 else f"{n} cases"


def run_verdict(df: pd.DataFrame, baselines, names=None) -> list[str]:
    """One sentence per baseline of :data:`SAME_TIMES` that ran: on how many cases the homotopy
    is worse, on which metrics and by how much at most (and where), or that it is not.
    ``names`` (a Series like ``df``'s index) names the cases; default their ``case_id``."""
    names = df["case_id"] if names is None else names
    out = []
    for b in (b for b in SAME_TIMES if b in baselines):
        f = factors(df, b)
        if f.empty:
            continue
        compared = int((df["status"].isin(_OK)
                        & df[f"{b}_status"].astype(str).isin(TRUSTED)).sum())
        if not compared:
            continue
        metrics = [c for c, _, _ in COMPARED]
        worse = f[metrics].notna().any(axis=1)
        if not worse.any():
            out.append(f"not worse than {SAME_TIMES[b]} at the same times on any of the "
                       f"{compared} cases compared (overshoot, peak |v|, |a|, |j|)")
            continue
        items = []
        for m, name, unit in COMPARED:
            col = f[m]
            if col.notna().any():
                i = col.idxmax()
                count = int(col.notna().sum())
                where = f"{_cases(count)}, most: {names[i]}" if compared > 1 else ""
                items.append(factor_text(col[i], f.at[i, f"{m}_homotopy"], name, unit, compared > 1)
                             + (f" ({where})" if where else ""))
        out.append(f"WORSE than {SAME_TIMES[b]} at the same times on {int(worse.sum())} of "
                   f"{_cases(compared)}: " + "; ".join(items))
    return out


def compared_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows a verdict is about: every case; of a design run its references and best
    designs, not the points of its fronts."""
    return df[df["role"] != "front"] if "role" in df else df


def run_lines(out) -> list[str]:
    """The verdicts of the run directory ``out`` (:func:`run_verdict` of its compared rows),
    read from the columns they need only; none when no baseline of :data:`SAME_TIMES` ran."""
    columns = list((read_manifest(out) or {}).get("columns") or [])
    baselines = [b for b in SAME_TIMES if f"{b}_status" in columns]
    if not baselines:
        return []
    metrics = ("status", "q_max", "q_min", *(m for m, _, _ in COMPARED))
    wanted = {"case_id", "series", "role", "label", "q0", "via", "final", *metrics,
              *(f"{b}_{m}" for b in baselines for m in metrics)}
    wanted |= {c for c in columns if c.startswith("via_")}
    df = compared_rows(read_results(out, [c for c in columns if c in wanted]))
    names = df["series"] if "series" in df else df["case_id"]
    if "role" in df:  # a design run: the problem's label, reference or design
        names = df["label"].fillna("").where(df["label"].fillna("") != "", names) + " " + df["role"]
    return run_verdict(df, baselines, names)
