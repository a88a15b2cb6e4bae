"""Results of any run: every case against each baseline that ran (a table, capped for large
runs), and for a 1-D sweep the metrics and t_s / T* against its axis."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ...baselines.registry import method, title
from ...baselines.result import TRUSTED
from ...study.vias import via_count
from ...verdicts import SAME_TIMES, case_verdicts, ends_moving
from ..blocks import UNBOUNDED_NOTE, Figure, Section, Table, Text, cells, fmt, fmt_peak, short
from ..plots import axis_label, png, rgb
from ..run import SOLVERS, Run, case_words, one_per_case, varying_inputs
from .figures import SMOOTH_JERK
from .fixed_times import BOUNDS, FIXED_TIME, MIN_JERK
from .fixed_times import ratio as fixed_ratio
from .sweeps import RATIO_BASELINES, fix_other_axes, grid_of, log_spaced, sweep_axes

__all__ = ["section", "MAX_ROWS", "PART_ROWS", "MAIN_METRICS", "END_METRICS", "reference_ratio",
           "trusted_ratio", "flag_columns", "MOVING"]

#: A run of at most this many cases gets every case in its tables.
MAX_ROWS = 60
#: Otherwise: the first, the smallest and the largest t_s / T*, this many each.
PART_ROWS = 20
#: The homotopy's main metrics: (column, label with unit).
MAIN_METRICS = (("overshoot", "overshoot (deg)"), ("v_peak", "peak |v| (deg/s)"),
                ("a_peak", "peak |a| (deg/s²)"), ("j_peak", "peak |j| (deg/s³)"))
#: The end state of a motion: (column, label with unit).
END_METRICS = (("v_end", "v_end (deg/s)"), ("a_end", "a_end (deg/s²)"))
#: The mark of a row whose homotopy ends moving while the baselines end at rest.
MOVING = "⚠ ends moving; the baselines at rest"
#: Digits of durations and ratios in the tables (the other cells: 4).
DIGITS = 6
#: Points of a line plot up to which every point gets a marker.
MARKED = 200
#: Line styles of the baselines in turn, so that curves that coincide (toppra and the exact
#: optimum on the same path) both show.
DASHES = ("-", (0, (5, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)))


def trusted_ratio(df: pd.DataFrame, b: str) -> np.ndarray:
    """t_s / T* of baseline ``b`` where its status is trusted (:data:`TRUSTED`), NaN elsewhere
    and for a baseline with a ratio of its own (a fixed-time one's is of peaks,
    :mod:`.fixed_times`)."""
    if b in FIXED_TIME or method(b).ratio is not None:
        return np.full(len(df), np.nan)
    ratio = df[f"{b}_ratio"].to_numpy(float)
    return np.where(df[f"{b}_status"].astype(str).isin(TRUSTED).to_numpy(), ratio, np.nan)


def reference_ratio(run: Run) -> str | None:
    """The baseline whose t_s / T* ranks the cases: the first of :data:`RATIO_BASELINES`
    (the exact optimum before toppra) with a trusted ratio somewhere."""
    order = ("optimal_path", *(b for b in RATIO_BASELINES if b != "optimal_path"))
    for b in order:
        if b in run.baselines and np.isfinite(trusted_ratio(run.df, b)).any():
            return b
    return None


def section(run: Run) -> Section | None:
    df = run.df
    if df.empty:
        return None
    blocks: list = [Text(
        "Every case of the run: its inputs that vary, status and main metrics, then per "
        "baseline its duration T, t_s / T (the homotopy's duration over the baseline's: above "
        "1 the baseline is faster) and status. A ratio is shown only where the baseline's "
        f"duration is trusted (status {' or '.join(TRUSTED)}); elsewhere the status says why. "
        "Rows are named by each case's `series` (its label, else the inputs that vary).")]
    blocks += _matrix(run)
    blocks += _sweep_plots(run)
    blocks += _case_tables(run)
    return Section("Results", "results", blocks)


def matrix_column(b: str) -> str:
    """A baseline's column in the case x baseline matrix: its t_s / T, or for a fixed-time
    baseline the homotopy's peak over the least possible (``"least_jerk |j| / least"``)."""
    if b in BOUNDS:
        return f"{b} {BOUNDS[b][1]} / least"
    if b == MIN_JERK:
        return f"{b} ∫j² / spline's"
    return f"{b} t_s / T"


def _matrix(run: Run) -> list:
    """The case x baseline matrix: a row per case (one a case where both solvers ran), a
    column per baseline: t_s / T (trusted durations only), and where the fixed-time baselines
    ran, the homotopy's peaks over the least possible at the same times."""
    names = run.baselines
    if not names:
        return []
    shown, note = _shown(run, one_per_case(run.df))
    out = pd.DataFrame({"case": shown["series"].astype(str)}, index=shown.index)
    for b in names:
        values = fixed_ratio(shown, b) if b in FIXED_TIME else trusted_ratio(shown, b)
        out[matrix_column(b)] = [fmt_peak(v) for v in values]
    fixed = [b for b in names if b in FIXED_TIME]
    caption = ("Cases × baselines: t_s / T (the homotopy's duration over the baseline's, above "
               "1 the baseline is faster; – where the duration is not trusted)"
               + ("; at the same times, the homotopy's peak |v|, |a|, |j| over the least "
                  "possible and its ∫j² over the minimum-jerk spline's (at least 1; unbounded "
                  "where the homotopy's derivative below jumps)" if fixed else "")
               + (" — the rows of the case tables below" if note else ""))
    return [Table(out.reset_index(drop=True), caption)]


# ---------------------------------------------------------------------------------------------
# The tables of cases


def _shown(run: Run, df: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """The rows of the tables (of ``df``, one a case) and a sentence on which they are."""
    if len(df) <= MAX_ROWS:
        return df.assign(_why=""), ""
    ref = reference_ratio(run)
    parts = [df.head(PART_ROWS).assign(_why="first")]
    what = f"the first {PART_ROWS} in study order"
    if ref is not None:
        r = pd.Series(trusted_ratio(df, ref), index=df.index).dropna().sort_values(kind="stable")
        parts += [df.loc[r.index[:PART_ROWS]].assign(_why=f"smallest t_s / T ({ref})"),
                  df.loc[r.index[::-1][:PART_ROWS]].assign(_why=f"largest t_s / T ({ref})")]
        what += (f", the {PART_ROWS} with the smallest and the {PART_ROWS} with the largest "
                 f"t_s / T against {ref}")
    shown = pd.concat(parts)
    shown = shown[~shown.index.duplicated(keep="first")]
    return shown, (f"**{len(df)} {case_words(run)[1]}: the tables show {len(shown)} of them**, {what} "
                   "(column `shown`); every case is in `results.parquet`.")


def _case_tables(run: Run) -> list:
    df = one_per_case(run.df)  # the closed form and the iteration of a case: one row
    shown, note = _shown(run, df)
    lead = ["case"] + (["shown"] if note else [])
    inputs = [c for c in varying_inputs(df) if c in shown]
    metrics = [c for c, _ in MAIN_METRICS if c in shown] + (["continuity"] if "continuity" in
                                                            shown else [])
    metrics += [f"continuity_{j}" for j in range(via_count(shown.columns))]  # at each t_j
    metrics += [c for c, _ in END_METRICS if c in shown]
    cases = pd.DataFrame({"case": shown["series"], "shown": shown["_why"]})[lead]
    solvers = [SOLVERS] if SOLVERS in shown else []  # which solvers ran it, and how each ended
    cases = pd.concat([cases, cells(shown[["case_id", *inputs, "status", *solvers, *metrics]])],
                      axis=1)
    flags = flag_columns(shown, run.baselines)
    cases = pd.concat([cases, flags], axis=1)
    blocks: list = [Text(note)] if note else []
    marked = flags.ne("").any(axis=1).to_numpy() if len(flags.columns) else None
    blocks.append(Table(cases.reset_index(drop=True),
                        "Cases: inputs that vary, status, the homotopy's metrics and end state"
                        + (", and where it is worse than a motion through the same waypoints "
                           "at the same times" if "verdict" in flags else ""),
                        None if marked is None else ["warn" if m else "" for m in marked]))
    if any((shown[c] == np.inf).any() for c, _ in MAIN_METRICS if c in shown):
        blocks.append(Text(UNBOUNDED_NOTE))
    if run.baselines:
        blocks.append(Table(_baseline_table(shown, run.baselines, lead).reset_index(drop=True),
                            "Cases against each baseline: t_s (s), and per baseline T (s), "
                            "t_s / T and status (no ratio where the duration is not trusted) "
                            "and its end state v_end (deg/s), a_end (deg/s²)"))
    return blocks


def flag_columns(shown: pd.DataFrame, baselines: list[str]) -> pd.DataFrame:
    """A case's marks: ``verdict`` (where the homotopy is worse than Williams' polynomial or
    the minimum-jerk spline, with the factor; when one of them ran) and ``end`` (it ends
    moving while the baselines end at rest; when a baseline has an end state)."""
    out = pd.DataFrame(index=shown.index)
    if any(b in baselines for b in SAME_TIMES):
        out["verdict"] = case_verdicts(shown, baselines)
    ends = [b for b in baselines if f"{b}_v_end" in shown]
    if ends and "v_end" in shown:
        out["end"] = np.where(ends_moving(shown, ends), MOVING, "")
    return out


def _baseline_table(shown: pd.DataFrame, baselines: list[str], lead: list[str]) -> pd.DataFrame:
    out = pd.DataFrame({"case": shown["series"], "shown": shown["_why"]}, index=shown.index)[lead]
    out["case_id"] = shown["case_id"]
    out["t_s (s)"] = [fmt(v, DIGITS) for v in shown["t_s"].to_numpy(float)]
    for b in baselines:
        out[f"{b} T (s)"] = [fmt(v, DIGITS) for v in shown[f"{b}_duration"].to_numpy(float)]
        out[f"{b} t_s / T"] = [fmt(v, DIGITS) for v in trusted_ratio(shown, b)]
        out[f"{b} status"] = [short(v, 40) for v in shown[f"{b}_status"].astype(str)]
        for c, _ in END_METRICS:
            if f"{b}_{c}" in shown:
                out[f"{b} {c}"] = [fmt(v) for v in shown[f"{b}_{c}"].to_numpy(float)]
    return out


# ---------------------------------------------------------------------------------------------
# A 1-D sweep: lines against the axis


def _sweep_plots(run: Run) -> list:
    """Metrics and t_s / T against the one numeric axis of a 1-D sweep (none otherwise)."""
    grid = grid_of(run)
    if grid is None:
        return []
    axes = sweep_axes(run, grid)
    if len(axes) != 1:
        return []
    name, col, _ = axes[0]
    mask, fixed = fix_other_axes(run, grid, {name})
    d = run.df[mask].sort_values(col, kind="stable")
    x = d[col].to_numpy(float)
    log = log_spaced(np.unique(x))
    where = f" (the other axes fixed at {', '.join(fixed)})" if fixed else ""
    blocks: list = [Figure("sweep-metrics", png(_metrics_figure(d, col, x, log)),
                           f"The main metrics against `{col}`{where}: the homotopy and the "
                           "baselines with a smooth jerk (Williams, ruckig); gaps: no value "
                           "(the case or the baseline failed)."
                           + (" Log axis: the axis is log-spaced." if log else ""))]
    ratios = [b for b in run.baselines if np.isfinite(trusted_ratio(d, b)).any()]
    if ratios:
        untrusted = {b: int((~np.isfinite(trusted_ratio(d, b))).sum()) for b in ratios}
        gaps = ", ".join(f"{b} {k}" for b, k in untrusted.items() if k)
        blocks.append(Figure("sweep-ratios", png(_ratio_figure(d, col, x, log, ratios)),
                             f"t_s / T per baseline and the durations against `{col}`{where}; "
                             "only trusted durations are drawn"
                             + (f" (cases without one: {gaps})" if gaps else "") + "."))
    return blocks


def _metrics_figure(d: pd.DataFrame, col: str, x: np.ndarray, log: bool) -> MplFigure:
    fig = MplFigure(figsize=(11.0, 7.0), layout="constrained")
    axs = fig.subplots(2, 2, sharex=True).ravel()
    methods = [m for m in SMOOTH_JERK if m == "homotopy" or f"{m}_j_peak" in d]
    for ax, (metric, label) in zip(axs, MAIN_METRICS, strict=True):
        own = d[metric].to_numpy(float)
        own = own[np.isfinite(own)]
        top = float(own.max()) if own.size else 0.0
        ylog = bool(own.size and own.min() > 0 and top / own.min() > 100)
        if ylog:
            ax.set_yscale("log")
        for m in methods:
            c = metric if m == "homotopy" else f"{m}_{metric}"
            if c not in d:
                continue
            y = d[c].to_numpy(float)
            if ylog:  # rounding noise of a zero (an overshoot of 1e-14 deg) leaves the axis
                y = np.where(y > 1e-9 * top, y, np.nan)
            ax.plot(x, y, color=rgb(m), lw=2.2 if m == "homotopy" else 1.5, ls=DASHES[
                    methods.index(m) % len(DASHES)], label=title(m), **_marker(x))
        ax.set_title(label)
        ax.set_xlabel(axis_label(col))
        if log:
            _log_x(ax)
    handles, labels = axs[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
    return fig


def _ratio_figure(d, col, x, log, ratios) -> MplFigure:
    fig = MplFigure(figsize=(11.0, 4.4), layout="constrained")
    ax_r, ax_t = fig.subplots(1, 2, sharex=True)
    ax_t.plot(x, d["t_s"].to_numpy(float), color=rgb("homotopy"), lw=2.2, label=title("homotopy"),
              zorder=3)
    for k, b in enumerate(ratios):
        r = trusted_ratio(d, b)
        style = dict(color=rgb(b), lw=1.7, ls=DASHES[k % len(DASHES)], label=title(b),
                     **_marker(x))
        ax_r.plot(x, r, **style)
        ax_t.plot(x, np.where(np.isfinite(r), d[f"{b}_duration"].to_numpy(float), np.nan),
                  **style)
    ax_r.axhline(1.0, color="0.3", ls="--", lw=1.0)
    ax_r.set_title("t_s / T  (above 1: the baseline is faster)")
    ax_t.set_title("duration (s): homotopy t_s and each baseline's T")
    for ax in (ax_r, ax_t):
        ax.set_xlabel(axis_label(col))
        if log:
            _log_x(ax)
    handles, labels = ax_t.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(labels)),
               frameon=False)
    return fig


def _marker(x: np.ndarray) -> dict:
    """Markers on the points of a short line (a long one is drawn as a line only: fast)."""
    return {"marker": "o", "ms": 3} if len(x) <= MARKED else {}


def _log_x(ax) -> None:
    """A log x axis with plain tick labels at 1, 2 and 5 per decade."""
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
