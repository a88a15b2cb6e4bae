"""Verdicts: where the homotopy is worse than a motion through the same waypoints at the same
times (Williams' polynomial, the minimum-jerk spline), on overshoot and peak |v|, |a|, |j|, and
by what factor, in words a reader cannot miss.

Both the report (its summary and each case's row) and the run's last line on the command line
say the same, from the results table alone: the homotopy's metric columns against the
baseline's ``<name>_<metric>``, where both are solved (the homotopy's status exact or
converged, the baseline's trusted).  With several via points the baselines have no per-segment
overshoot: both methods are compared on their excursion beyond the waypoints' range instead
(named so).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .baselines.registry import BASELINES
from .baselines.result import TRUSTED
from .rundir import read_manifest, read_results
from .study.solvers import KEY_COLUMNS, one_per_case
from .study.vias import via_count

__all__ = ["SAME_TIMES", "COMPARED", "WORSE", "factors", "case_verdicts", "run_verdict", "row_word",
           "angle_unit", "factor_text", "compared_rows", "run_lines", "REST", "at_rest",
           "ends_moving", "moving_line"]

#: Baselines through the same waypoints at the same times as the homotopy, and how a sentence
#: names them.
SAME_TIMES = {"williams": "Williams' polynomial", "min_jerk": "the minimum-jerk spline"}
#: The metrics compared: (column, the verdict's name, unit).
COMPARED = (("overshoot", "overshoot", "deg"), ("v_peak", "|v|", "deg/s"),
            ("a_peak", "|a|", "deg/s²"), ("j_peak", "|j|", "deg/s³"))
#: The homotopy is worse where its metric exceeds the baseline's by more than this factor
#: (1 %: beyond the metrics' sampling and rounding).
WORSE = 1.01
#: An overshoot at most this fraction of the waypoints' span counts as none (0.01 %: 0.027 deg on
#: a 270 deg span; a 10,000-case sweep found 0.001 deg "worse than none" at 1e-6).
NOISE = 1e-4
#: A motion ends at rest where its end velocity is at most this fraction of its peak |v|.
REST = 1e-6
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
    out.attrs["multi"] = multi
    out.attrs["angle"] = angle_unit(df)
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
    worse = [(m, name, unit) for m, name, unit in _compared(f) if not np.isnan(f.at[i, m])]
    return sorted(worse, key=lambda c: -f.at[i, c[0]])


def angle_unit(df: pd.DataFrame) -> str:
    """The unit of the rows' positions: ``"rad"`` in a robot study (its joints), else ``"deg"``."""
    return "rad" if "robot" in df and df["robot"].notna().any() else "deg"


def _compared(f: pd.DataFrame) -> tuple:
    """:data:`COMPARED` as a verdict names them, in the rows' angle unit (``f.attrs["angle"]``);
    with several via points the overshoot is the excursion beyond the waypoints' range
    (``f.attrs["multi"]``)."""
    angle = f.attrs.get("angle", "deg")
    return tuple((m, "excursion" if m == "overshoot" and f.attrs.get("multi") else name,
                  unit.replace("deg", angle)) for m, name, unit in COMPARED)


def _short(baseline: str) -> str:
    return {"williams": "Williams", "min_jerk": "min-jerk"}.get(baseline, baseline)


#: What a verdict calls the rows it compares, by the run's kind (a paper run's rows are the
#: article's figures, a robot run's the motions' joints; a design run's mix designs and their
#: references): "case" for the others.
ROW_WORDS = {"paper": "figure", "robot": "joint", "design": "row"}


def row_word(kind: str | None) -> str:
    """The word for a row of a run of ``kind`` (:data:`ROW_WORDS`)."""
    return ROW_WORDS.get(str(kind), "case")


def _cases(n: int, word: str = "case") -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def run_verdict(df: pd.DataFrame, baselines, names=None, word: str = "case") -> list[str]:
    """One sentence per baseline of :data:`SAME_TIMES` that ran: on how many cases the homotopy
    is worse, on which metrics and by how much at most (and where), or that it is not.
    ``names`` (a Series like ``df``'s index) names the cases; default their ``case_id``;
    ``word`` is what a row is called (:func:`row_word`)."""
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
            what = ", ".join(name for _, name, _ in _compared(f))
            out.append(f"the homotopy is not worse than {SAME_TIMES[b]} at the same times on "
                       f"any of the {_cases(compared, word)} compared ({what})")
            continue
        items = []
        for m, name, unit in _compared(f):
            col = f[m]
            if col.notna().any():
                i = col.idxmax()
                count = int(col.notna().sum())
                where = f"{_cases(count, word)}, most: {names[i]}" if compared > 1 else ""
                items.append(factor_text(col[i], f.at[i, f"{m}_homotopy"], name, unit,
                                         compared > 1) + (f" ({where})" if where else ""))
        out.append(f"the homotopy is WORSE than {SAME_TIMES[b]} at the same times on "
                   f"{int(worse.sum())} of {_cases(compared, word)}: " + "; ".join(items))
    return out


def at_rest(df: pd.DataFrame, prefix: str = "") -> np.ndarray:
    """Whether each row's motion (``prefix`` ``""``: the homotopy's, ``"<name>_"``: a
    baseline's) ends at rest, ``|v_end| <= REST * peak |v|``; NaN without an end velocity."""
    v = df[f"{prefix}v_end"].to_numpy(float) if f"{prefix}v_end" in df else np.full(len(df),
                                                                                    np.nan)
    peak = df[f"{prefix}v_peak"].to_numpy(float) if f"{prefix}v_peak" in df else np.abs(v)
    with np.errstate(invalid="ignore"):
        scale = np.where(np.isfinite(peak), peak, 0.0)
        rest = (np.abs(v) <= REST * scale + 1e-9).astype(float)
    return np.where(np.isnan(v), np.nan, rest)


def ends_moving(df: pd.DataFrame, baselines) -> np.ndarray:
    """Rows whose homotopy ends moving while every baseline with a trusted end state ends at
    rest (at least one): the end conditions differ, and so do the comparisons of time and
    peaks.  A baseline that takes the homotopy's own end conditions (an ``<name>_end_condition``
    column: the least-peak motions) does not count."""
    moving = (at_rest(df) == 0.0) & df["status"].isin(_OK).to_numpy()
    any_base, all_rest = np.zeros(len(df), bool), np.ones(len(df), bool)
    for b in baselines:
        if f"{b}_v_end" not in df or f"{b}_end_condition" in df:
            continue
        trusted = df[f"{b}_status"].astype(str).isin(TRUSTED).to_numpy()
        rest = at_rest(df, f"{b}_")
        known = trusted & ~np.isnan(rest)
        any_base |= known
        all_rest &= ~known | (rest == 1.0)
    return moving & any_base & all_rest


def moving_line(df: pd.DataFrame, baselines, word: str = "case") -> str | None:
    """A sentence on the rows :func:`ends_moving` marks (``word``: what a row is called), None
    without any."""
    marked = ends_moving(df, baselines)
    if not marked.any():
        return None
    v = np.abs(df["v_end"].to_numpy(float)[marked])
    lo, hi = v.min(), v.max()
    span = f"{lo:.3g}" if lo == hi else f"{lo:.3g} to {hi:.3g}"
    return (f"the homotopy ends moving (|v_end| {span} {angle_unit(df)}/s) on "
            f"{_cases(int(marked.sum()), word)} "
            "where the baselines end at rest")


def compared_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows a verdict is about: every case, once where several solvers ran it
    (:func:`pipeline.study.solvers.one_per_case`); of a design run its references and best
    designs, not the points of its fronts."""
    return one_per_case(df[df["role"] != "front"] if "role" in df else df)


def run_lines(out) -> list[str]:
    """The verdicts of the run directory ``out``: :func:`run_verdict` of its compared rows and
    :func:`moving_line`, read from the columns they need only."""
    manifest = read_manifest(out) or {}
    columns, word = list(manifest.get("columns") or []), row_word(manifest.get("kind"))
    ran = [b for b in BASELINES if f"{b}_status" in columns and f"{b}_v_end" in columns]
    if not ran or "v_end" not in columns:
        return []
    metrics = ("status", "q_max", "q_min", "v_end", "end_condition",
               *(m for m, _, _ in COMPARED))
    wanted = {"case_id", "series", "role", "label", "robot", "method", *KEY_COLUMNS, *metrics,
              *(f"{b}_{m}" for b in ran for m in metrics)}
    wanted |= {c for c in columns if c.startswith("via_")}
    df = compared_rows(read_results(out, [c for c in columns if c in wanted]))
    moving = moving_line(df, ran, word)
    return run_verdict(df, ran, row_names(df), word) + ([moving] if moving else [])


def row_names(df: pd.DataFrame) -> pd.Series:
    """What a verdict calls each row: its series (else its case id); a design run's rows the
    problem's label (else its series) and the role, ``"Fig. 8 design"``."""
    names = df["series"].astype(str) if "series" in df else df["case_id"].astype(str)
    if "role" not in df:
        return names
    label = df["label"].fillna("").astype(str) if "label" in df else names
    return label.where(label != "", names) + " " + df["role"].astype(str)
