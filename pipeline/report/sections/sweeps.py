"""Sweeps: heat maps over the study's first two numeric axes and the best cases by each metric
(the grid's axes are also what the Results section plots a 1-D sweep against)."""

from __future__ import annotations

import math
import re
import shlex
from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm, Normalize
from matplotlib.figure import Figure as MplFigure
from matplotlib.patches import Patch

from ...core.domain import INPUTS
from ...paper import FIGURES
from ...study.vias import component, via_count
from ..blocks import Figure, Heading, Section, Table, Text, cells, fmt
from ..plots import axis_label, png
from ..run import OK_STATUS, Run, case_columns, view_cmd

#: Baselines with a duration ratio t_s / T*, in the order the histogram shows them.
RATIO_BASELINES = ("toppra_path", "optimal_path", "toppra_waypoints", "ruckig")
CONTINUITY_COLORS = {"C2": "#1a9850", "C1": "#91cf60", "C0": "#fee08b", "-": "#bdbdbd"}
#: Rows of each best-case table.
TOP = 10
#: Why t_s / T* can be below 1 (measured; see tests/baselines/test_time_optimal.py).
RATIO_CAVEAT = ("The planners start and end at rest and keep the velocity continuous; a homotopy "
                "trajectory that jumps in velocity at t_v (C0) or ends moving (the article's "
                "sharp end) can therefore beat them (t_s / T* < 1). For C1 trajectories that end at "
                "rest, t_s / T* >= 1 holds (exactly for optimal_path, within toppra's error).")


@dataclass
class _Grid:
    """Cases of a study indexed by their position along each axis."""

    axes: list  # [(axis name, column or None, length)]
    index: pd.DataFrame  # one column per axis (positions), aligned with the results


#: An axis over one via point's entry of a ``[via_points]`` table: ``a_v[1]`` (or ``a_v``: one
#: value for every via point, the same in each column).
_VIA_ENTRY = re.compile(r"^(via|t_v|n_v|a_v)(?:\[(\d+)\])?$")


def _axis_column(name: str) -> str | None:
    """The results column an axis of the study runs along (None: a zip group, a design's)."""
    section, _, key = name.partition(".")
    if section == "via_points":
        m = _VIA_ENTRY.match(key)
        return component(m.group(1), int(m.group(2) or 0)) if m else None
    return key if section in ("inputs", "limits", "solver") else None


def grid_of(run: Run) -> _Grid | None:
    """Axis positions of every case, from the study's expansion order (first slowest)."""
    study = run.study
    if study is None or not study.axes:
        return None
    axes = [(n, _axis_column(n), int(k)) for n, k in study.axes]
    order = run.study_cases["case_id"]
    pos = pd.Series(np.arange(len(order)), index=order.to_numpy())
    k = run.df["case_id"].map(pos)
    if k.isna().any():
        return None
    idx = np.unravel_index(k.to_numpy(np.int64), [n for _, _, n in axes])
    return _Grid(axes, pd.DataFrame({n: i for (n, _, _), i in zip(axes, idx, strict=True)},
                                    index=run.df.index))


def sweep_axes(run: Run, grid: _Grid) -> list:
    df = run.df
    out = []
    for name, col, n in grid.axes:
        if col and n > 1 and col in df and pd.api.types.is_numeric_dtype(df[col]):
            out.append((name, col, n))
    return out


def section(run: Run) -> Section | None:
    grid = grid_of(run)
    if grid is None:
        return None
    axes = sweep_axes(run, grid)
    if len(axes) < 2:
        return None
    (xa, xc, _), (ya, yc, _) = axes[:2]
    mask, fixed = fix_other_axes(run, grid, {xa, ya})
    blocks: list = [Text(
        f"Grid axes: {' × '.join(f'`{n}` ({k})' for n, _, k in grid.axes)}. Heat maps over "
        f"`{xc}` × `{yc}`" + (f", the other axes fixed at {', '.join(fixed)}" if fixed else "")
        + "." + (" Gray cells: no value (the case failed)." if not run.df.loc[mask, "status"]
                 .isin(OK_STATUS).all() else ""))]
    maps = _heat_metrics(run.df)
    marks = _article_points(run.df[mask], xc, yc)
    fig = _heatmaps_figure(run.df[mask], grid.index[mask], (xa, xc), (ya, yc), maps, marks)
    caption = f"{', '.join(lbl for _, lbl, _ in maps)} over {xc} × {yc}."
    if marks:
        caption += " Stars: the article's " + ", ".join(m[0] for m in marks) + " (same other inputs)."
    blocks.append(Figure("sweep-heatmaps", png(fig), caption))
    blocks.append(Text("The distribution of t_s / T* over all cases is in the Baselines section."))
    blocks += _best_tables(run)
    return Section("Sweeps", "sweeps", blocks)


def fix_other_axes(run: Run, grid: _Grid, keep: set) -> tuple[np.ndarray, list[str]]:
    """Rows with every other axis at its first position (the method axis: closed form)."""
    df = run.df
    mask = np.ones(len(df), bool)
    fixed = []
    for name, col, n in grid.axes:
        if name in keep or n <= 1:
            continue
        pos = grid.index[name].to_numpy()
        want = 0
        if col == "method" and df["method"].eq("closed-form").any():
            want = int(pos[df["method"].eq("closed-form").to_numpy()][0])
        sel = pos == want
        mask &= sel
        if col and col in df:
            fixed.append(f"`{col}` = {fmt(df.loc[sel, col].iloc[0], 6)}")
        else:
            first = df.loc[sel].iloc[0]
            cols = [c for c in ("label", *INPUTS) if c in df and df[c].astype(str).nunique() > 1]
            fixed.append(f"`{name}` at its first value ("
                         + ", ".join(f"{c} = {fmt(first[c], 6)}" for c in cols[:4]) + ")")
    return mask, fixed


def _article_points(df: pd.DataFrame, xc: str, yc: str) -> list:
    """The article's figures whose other inputs equal the map's: (label, x, y) inside it."""
    if df.empty or xc not in INPUTS or yc not in INPUTS:
        return []
    first = df.iloc[0]
    out = []
    for label, p in FIGURES.items():
        same = all(np.isclose(p[k], float(first[k]), rtol=1e-3, atol=1e-9)
                   for k in INPUTS if k not in (xc, yc))
        x, y = p[xc], p[yc]
        inside = (df[xc].min() <= x <= df[xc].max()) and (df[yc].min() <= y <= df[yc].max())
        if same and inside:
            out.append((label, x, y))
    return out


# ---------------------------------------------------------------------------------------------
# Heat maps


def _heat_metrics(df: pd.DataFrame) -> list:
    """(column, label with unit, kind) of the heat maps present in the results."""
    out = [("overshoot", "overshoot (deg)", "num"), ("j_peak", "peak |jerk| (deg/s³)", "num")]
    if "toppra_path_ratio" in df:
        out.append(("toppra_path_ratio", "t_s / T* (toppra_path)", "num"))
    elif "optimal_path_ratio" in df:
        out.append(("optimal_path_ratio", "t_s / T* (optimal_path)", "num"))
    k = via_count(df.columns)
    out.append(("continuity", "continuity class at t_v" if not k else
                f"weakest continuity class of t_1 .. t_{k}", "cat"))
    return [m for m in out if m[0] in df]


def _axis_values(df: pd.DataFrame, pos: np.ndarray, col: str, n: int) -> np.ndarray:
    vals = np.full(n, np.nan)
    s = pd.Series(df[col].to_numpy(float)).groupby(pos).first()
    vals[s.index.to_numpy(int)] = s.to_numpy()
    return vals


def log_spaced(v: np.ndarray) -> bool:
    """Whether sorted axis values are geometrically spaced (a log range): drawn on a log axis."""
    if v.size < 2 or not np.all(v > 0):
        return False
    d = np.diff(np.log(v))
    return bool(np.all(d > 0) and np.allclose(d, d[0], rtol=1e-3))


def _edges(v: np.ndarray) -> tuple[np.ndarray, bool]:
    """Cell edges around sorted values; geometric spacing gives log edges (and a log axis)."""
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]), False
    log = log_spaced(v)
    w = np.log(v) if log else v
    mid = (w[1:] + w[:-1]) / 2
    e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return (np.exp(e) if log else e), log


def _heatmaps_figure(df, index, x, y, maps, marks=()) -> MplFigure:
    (xa, xc), (ya, yc) = x, y
    px, py = index[xa].to_numpy(), index[ya].to_numpy()
    nx, ny = int(px.max()) + 1, int(py.max()) + 1
    xv, yv = _axis_values(df, px, xc, nx), _axis_values(df, py, yc, ny)
    ox, oy = np.argsort(xv), np.argsort(yv)
    (ex, logx), (ey, logy) = _edges(xv[ox]), _edges(yv[oy])
    ncols = 2 if len(maps) > 1 else 1
    nrows = math.ceil(len(maps) / ncols)
    fig = MplFigure(figsize=(6.2 * ncols, 4.8 * nrows), layout="constrained")
    axs = np.atleast_1d(fig.subplots(nrows, ncols)).ravel()
    for ax, (col, label, kind) in zip(axs, maps, strict=False):
        Z = np.full((ny, nx), np.nan) if kind == "num" else np.full((ny, nx), None, object)
        Z[py, px] = df[col].to_numpy(float if kind == "num" else object)
        Z = Z[np.ix_(oy, ox)]
        ax.set_facecolor("#d9d9d9")
        if kind == "num":
            _numeric_map(fig, ax, ex, ey, Z.astype(float), label)
        else:
            _category_map(ax, ex, ey, Z)
        for name, mx, my in marks:
            ax.plot(mx, my, marker="*", ms=15, color="white", mec="black", mew=1.0, zorder=5)
            ax.annotate(name, (mx, my), xytext=(-9, -9), textcoords="offset points", fontsize=10,
                        ha="right", va="top",
                        color="black", bbox=dict(boxstyle="round,pad=0.15", fc="white", alpha=0.8))
        ax.set_title(label)
        ax.set_xlabel(axis_label(xc, suffix="log" if logx else ""))
        ax.set_ylabel(axis_label(yc, suffix="log" if logy else ""))
        ax.grid(False)
        if logx:
            ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
    for ax in axs[len(maps):]:
        ax.set_visible(False)
    return fig


def _numeric_map(fig, ax, ex, ey, Z, label) -> None:
    v = Z[np.isfinite(Z)]
    norm, extend = None, "neither"
    if v.size and v.min() > 0 and v.max() / v.min() > 100:
        norm = LogNorm(float(v.min()), float(v.max()))
    elif v.size:
        lo, hi = np.percentile(v, [1.0, 99.0])
        clip = (hi - lo) < 0.6 * (v.max() - v.min())  # a few outliers would flatten the map
        lo, hi = (float(lo), float(hi)) if clip else (float(v.min()), float(v.max()))
        norm = Normalize(lo, hi if hi > lo else lo + 1e-12)
        extend = "both" if clip else "neither"
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(Z), cmap="viridis", norm=norm,
                         shading="flat")
    if isinstance(norm, LogNorm):
        fig.colorbar(mesh, ax=ax, label=label + " (log color)")
    else:
        fig.colorbar(mesh, ax=ax, extend=extend,
                     label=label + (" (1st-99th percentile)" if extend != "neither" else ""))


def _category_map(ax, ex, ey, Z) -> None:
    cats = list(CONTINUITY_COLORS)
    code = np.full(Z.shape, np.nan)
    for k, c in enumerate(cats):
        code[Z == c] = k
    cmap = ListedColormap([CONTINUITY_COLORS[c] for c in cats])
    norm = BoundaryNorm(np.arange(len(cats) + 1) - 0.5, len(cats))
    ax.pcolormesh(ex, ey, np.ma.masked_invalid(code), cmap=cmap, norm=norm, shading="flat")
    present = [c for c in cats if (Z == c).any()]
    handles = [Patch(color=CONTINUITY_COLORS[c], label={"-": "point to point"}.get(c, c))
               for c in present]
    ax.legend(handles=handles, loc="lower left", framealpha=0.9, fontsize=9)


# ---------------------------------------------------------------------------------------------
# Best cases


def _best_specs(df: pd.DataFrame) -> list:
    """(column, ascending, title) of the best-case tables."""
    specs = [("overshoot", True, "least overshoot"), ("j_peak", True, "least peak |jerk|"),
             ("a_peak", True, "least peak |acceleration|")]
    ratio = next((f"{b}_ratio" for b in ("toppra_path", "optimal_path") if f"{b}_ratio" in df),
                 None)
    if ratio:
        specs.append((ratio, True, f"t_s / T* closest to 1 ({ratio[:-6]}: nearest time-optimal)"))
        specs.append((ratio, False, f"largest t_s / T* ({ratio[:-6]}: most slack)"))
    return [s for s in specs if s[0] in df]


def _best_tables(run: Run) -> list:
    df = run.df[run.df["status"].isin(OK_STATUS)]
    note, query = "solved cases only", 'status in ["exact", "converged"]'
    if df["method"].nunique() > 1 and df["method"].eq("closed-form").any():
        df = df[df["method"].eq("closed-form")]  # a converged iteration is the same trajectory
        note = "closed-form cases only: a converged iteration gives the same trajectory"
        query = 'method == "closed-form"'
    elif len(df) == len(run.df):
        query = ""
    if df.empty:
        return []
    base = case_columns(run.df)
    metrics = [c for c in ("overshoot", "j_peak", "a_peak", "toppra_path_ratio",
                           "optimal_path_ratio", "continuity") if c in df]
    blocks: list = [Heading(f"Best cases (top {TOP}, {note})"),
                    Text("Columns are named as in `results.parquet` (and for `--best`). Units: "
                         "overshoot deg, a_peak deg/s², j_peak deg/s³; t_s / T* ratios have none.")]
    for col, asc, title in _best_specs(df):
        d = df[np.isfinite(df[col].to_numpy(float))]
        d = d.sort_values(col, ascending=asc, kind="stable").head(TOP)
        cols = base + [c for c in [col, *metrics] if c not in base]
        cols = list(dict.fromkeys(cols))
        best = f"--best {col}" + ("" if asc else ":max") + f" --limit {TOP}"
        if query:
            best = f"--query {shlex.quote(query)} {best}"
        blocks.append(Table(cells(d[cols]), f"{title}; open them with `{view_cmd(run, best)}`"))
    return blocks
