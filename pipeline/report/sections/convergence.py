"""Convergence of the article's fixed-point iteration: traces and iteration counts against r."""

from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure as MplFigure

from ...cases import case_profiles
from ...paper import ARTICLE_ITERATIONS
from ..blocks import Figure, Section, Text
from ..plots import png, rgb
from ..run import Run, profile_inputs

#: At most this many traces are drawn, evenly spread over r.
MAX_TRACES = 12


def section(run: Run) -> Section | None:
    df = run.df
    fp = df[df.get("method", pd.Series("", index=df.index)).eq("fixed-point")]
    if fp.empty or "iterations" not in fp:
        return None
    blocks: list = [Text(
        "The article's feedback iteration (9) is the affine map S_v ← θv − r (S_f − S_v): it "
        "converges iff r < 1, linearly with rate r, to the closed form S_v* = (θv − r S_f) / "
        "(1 − r). The predicted count is the number of steps r^k |S_v0 − S_v*| takes to reach "
        "the tolerance.")]
    sample = _trace_sample(fp)
    if not sample.empty:
        _, recs = case_profiles(sample[profile_inputs(sample)], {})
        traces = {r.case_id: r.trace for r in recs if r.trace is not None and len(r.trace)}
        if traces:
            n_all = len(_iterating(fp))
            what = (f"all {n_all} fixed-point cases that iterate" if len(traces) == n_all
                    else f"{len(traces)} of {n_all} fixed-point cases that iterate, evenly spread "
                    "over the range of r")
            blocks.append(Figure("convergence-traces", png(_traces_figure(sample, traces)),
                                 f"S_v,i and |residual| against the iteration, {what}; color: r."))
    valid = fp[np.isfinite(fp["r"].to_numpy(float)) & (fp["iterations"].to_numpy(float) > 0)]
    if not valid.empty:
        blocks.append(Figure("iterations-vs-r", png(_iterations_figure(valid)),
                             "Observed and predicted iteration counts against r; cases that did "
                             "not converge are marked at the iteration where they stopped. The "
                             "article's counts (where printed) used an unstated stopping rule."))
    counts = fp["status"].value_counts()
    blocks.append(Text("Fixed-point cases: " + ", ".join(f"{int(v)} {k}" for k, v in
                                                         counts.items()) + "."))
    return Section("Convergence of the fixed-point iteration", "convergence", blocks)


def _iterating(fp: pd.DataFrame) -> pd.DataFrame:
    """Fixed-point cases with a via point that ran the iteration (converged or not)."""
    return fp[fp["status"].isin(("converged", "diverged", "max-iter"))
              & np.isfinite(fp["r"].to_numpy(float))]


def _trace_sample(fp: pd.DataFrame) -> pd.DataFrame:
    """Up to :data:`MAX_TRACES` fixed-point cases, evenly spread over the sorted r."""
    d = _iterating(fp).sort_values("r", kind="stable")
    if len(d) <= MAX_TRACES:
        return d
    conv = d[d["status"].eq("converged")]
    other = d[~d["status"].eq("converged")]
    n_other = min(len(other), MAX_TRACES // 3 if len(conv) else MAX_TRACES)
    parts = [_spread(conv, MAX_TRACES - n_other), _spread(other, n_other)]
    return pd.concat(parts).sort_values("r", kind="stable")


def _spread(d: pd.DataFrame, k: int) -> pd.DataFrame:
    """``k`` rows evenly spread over ``d`` (sorted), first and last included."""
    if k <= 0 or d.empty:
        return d.iloc[:0]
    return d.iloc[np.unique(np.round(np.linspace(0, len(d) - 1, min(k, len(d)))).astype(int))]


def _norm(values: np.ndarray):
    v = values[np.isfinite(values)]
    if v.size == 0:
        return Normalize(0.0, 1.0)
    lo, hi = float(v.min()), float(v.max())
    if lo > 0 and hi / lo > 20:
        return LogNorm(lo, hi)
    return Normalize(lo, hi if hi > lo else lo + 1.0)


def _traces_figure(sample: pd.DataFrame, traces: dict) -> MplFigure:
    fig = MplFigure(figsize=(11.0, 4.6), layout="constrained")
    ax_s, ax_r = fig.subplots(1, 2)
    r_all = sample["r"].to_numpy(float)
    norm = _norm(r_all)
    cmap = matplotlib.colormaps["viridis"]
    longest = 1
    drawn = []
    for row in sample.itertuples(index=False):
        tr = traces.get(row.case_id)
        if tr is None:
            continue
        i = tr["i"].to_numpy(float)
        s = tr["S_v"].to_numpy(float)
        res = np.abs(tr["residual"].to_numpy(float))
        longest = max(longest, int(i.max()) if i.size else 1)
        color = cmap(norm(row.r))
        name = f"{row.label} " if row.label else ""
        label = f"{name}r = {row.r:.4g} ({row.status})"
        ok = np.isfinite(s)
        ls = "-" if row.status == "converged" else "--"
        ax_s.plot(i[ok], s[ok], color=color, lw=1.6, ls=ls, label=label)
        drawn.append(row.case_id)
        good = np.isfinite(res) & (res > 0)
        ax_r.plot(i[good], res[good], color=color, lw=1.6, ls=ls)
    for ax in (ax_s, ax_r):
        ax.set_xlabel("iteration i")
        if longest > 200:
            ax.set_xscale("symlog", linthresh=10)
    _clip_diverged(ax_s, sample, traces, "S_v")
    _clip_diverged(ax_r, sample, traces, "residual")
    ax_s.set_ylabel("S_v,i (deg)")
    ax_s.set_title("feedback value S_v,i")
    ax_r.set_yscale("log")
    ax_r.set_ylabel("|residual| (deg)")
    ax_r.set_title("|residual| (log scale)")
    fig.legend(*ax_s.get_legend_handles_labels(), loc="outside lower center", fontsize=9,
               ncol=min(4, max(1, len(drawn))), frameon=False)
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax_r, label="r = P(t_v; t_s, n, a)")
    return fig


def _clip_diverged(ax, sample: pd.DataFrame, traces: dict, column: str) -> None:
    """Scale an axis to the cases that did not diverge; the diverged ones leave it."""
    div = sample["status"].eq("diverged").to_numpy()
    keep = [traces[c][column].to_numpy(float) for c in sample["case_id"][~div] if c in traces]
    keep = [v[np.isfinite(v) & ((v > 0) if column == "residual" else True)] for v in keep]
    keep = [np.abs(v) if column == "residual" else v for v in keep if v.size]
    if not div.any() or not keep:
        return
    lo, hi = min(float(v.min()) for v in keep), max(float(v.max()) for v in keep)
    if column == "residual":
        ax.set_ylim(lo / 10.0, hi * 1e3)
    else:
        pad = 0.08 * (hi - lo) if hi > lo else 1.0
        ax.set_ylim(lo - pad, hi + pad)
    ax.text(0.98, 0.02 if column != "residual" else 0.96,
            f"{int(div.sum())} diverged case(s) leave the axis", ha="right",
            va="bottom" if column != "residual" else "top", transform=ax.transAxes, fontsize=9,
            color="0.25")


def _iterations_figure(fp: pd.DataFrame) -> MplFigure:
    fig = MplFigure(figsize=(8.5, 5.0), layout="constrained")
    ax = fig.subplots()
    r = fp["r"].to_numpy(float)
    it = fp["iterations"].to_numpy(float)
    pred = fp["predicted_iterations"].to_numpy(float) if "predicted_iterations" in fp else \
        np.full(len(fp), np.nan)
    conv = fp["status"].eq("converged").to_numpy()
    ax.scatter(r[conv], it[conv], s=36, color=rgb("homotopy"), alpha=0.75,
               label="observed (converged)", zorder=3)
    okp = np.isfinite(pred) & (pred > 0)
    ax.scatter(r[okp], pred[okp], s=70, facecolors="none", edgecolors="black", lw=1.0,
               label="predicted", zorder=4)
    markers = {"diverged": ("X", "#d62728"), "max-iter": ("s", "#ff7f0e")}
    for status, (mk, color) in markers.items():
        sel = fp["status"].eq(status).to_numpy()
        if sel.any():
            ax.scatter(r[sel], it[sel], s=60, marker=mk, color=color, zorder=5,
                       label=f"{status} ({int(sel.sum())})")
    _article_iterations(ax, fp)
    if len(fp) <= MAX_TRACES and fp["label"].ne("").any():
        points: dict = {}
        for x, y, lab in zip(r, it, fp["label"], strict=True):
            points.setdefault((round(x, 6), y), []).append(lab)
        for (x, y), labs in points.items():
            ax.annotate(", ".join(labs), (x, y), xytext=(6, -12), textcoords="offset points",
                        fontsize=9)
    if np.nanmax(r) > 1.0:
        ax.axvline(1.0, color="0.3", ls="--", lw=1.0)
        ax.text(1.0, 0.02, " r = 1", transform=ax.get_xaxis_transform(), va="bottom", fontsize=9)
    ax.set_yscale("log")
    if np.nanmin(r) > 0 and np.nanmax(r) / np.nanmin(r) > 50:
        ax.set_xscale("log")
    ax.set_xlabel("r = P(t_v; t_s, n, a)")
    ax.set_ylabel("iterations")
    ax.set_title("iterations of the fixed-point method against r")
    ax.legend(loc="upper left")
    return fig


def _article_iterations(ax, fp: pd.DataFrame) -> None:
    """The article's printed iteration counts, for the cases labelled with its figures."""
    sel = fp[fp["label"].isin(list(ARTICLE_ITERATIONS))]
    sel = sel.drop_duplicates("label")
    if sel.empty:
        return
    ax.scatter(sel["r"].to_numpy(float), [ARTICLE_ITERATIONS[k] for k in sel["label"]], s=70,
               marker="D", color=rgb("williams"), edgecolors="black", lw=0.6, zorder=6,
               label="the article's printed count")
