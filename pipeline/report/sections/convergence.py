"""Convergence of the article's fixed-point iteration: traces and iteration counts against r
(with ``k`` via points: a trace per S_j, every rate r_j, counts against the largest rate)."""

from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure as MplFigure

from ...paper import ARTICLE_ITERATIONS
from ...run.cases import case_profiles
from ...study.vias import via_count
from ..blocks import Figure, Section, Table, Text, cells
from ..plots import png, rgb
from ..run import Run, largest_rate, profile_inputs, rate_columns

#: At most this many traces are drawn, evenly spread over r.
MAX_TRACES = 12


def section(run: Run) -> Section | None:
    df = run.df
    fp = df[df.get("method", pd.Series("", index=df.index)).eq("fixed-point")]
    if fp.empty or "iterations" not in fp:
        return None
    k = via_count(df.columns)
    fp = fp.assign(r_max=largest_rate(fp))  # r itself for one via point
    blocks: list = [Text(_INTRO if not k else _INTRO_K.format(k=k))]
    sample = _trace_sample(fp)
    if not sample.empty:
        _, recs = case_profiles(sample[profile_inputs(sample)], {})
        traces = {r.case_id: r.trace for r in recs if r.trace is not None and len(r.trace)}
        if traces:
            n_all = len(_iterating(fp))
            spread = "r" if not k else "the largest rate"
            what = (f"all {n_all} fixed-point cases that iterate" if len(traces) == n_all
                    else f"{len(traces)} of {n_all} fixed-point cases that iterate, evenly spread "
                    f"over the range of {spread}")
            if not k:
                blocks.append(Figure("convergence-traces", png(_traces_figure(sample, traces)),
                                     f"S_v,i and |residual| against the iteration, {what}; "
                                     "color: r."))
            else:
                blocks.append(Figure("convergence-traces",
                                     png(_via_traces_figure(sample, traces, k)),
                                     f"S_v[j] and |residual[j]| = |S(t_v_j) − via_j| against "
                                     f"the iteration for every via point j = 0 .. {k - 1} (a "
                                     f"column each, named as in results.parquet and the "
                                     f"recordings), {what}; color: the largest rate max_j r_j."))
    if k:
        blocks.append(Table(_rates_table(fp), f"Fixed-point cases: the rate r_j of every via "
                            f"point j = 0 .. {k - 1} (results.parquet's r_j), the largest (r_max, "
                            "which sets the predicted count) and the predicted and observed "
                            "iterations"))
    valid = fp[np.isfinite(fp["r_max"].to_numpy(float)) & (fp["iterations"].to_numpy(float) > 0)]
    if not valid.empty:
        against = "r" if not k else "the largest rate max_j r_j"
        blocks.append(Figure("iterations-vs-r", png(_iterations_figure(valid, k)),
                             f"Observed and predicted iteration counts against {against}; cases "
                             "that did not converge are marked at the iteration where they "
                             "stopped. The article's counts (where printed) used an unstated "
                             "stopping rule."))
    counts = fp["status"].value_counts()
    blocks.append(Text("Fixed-point cases: " + ", ".join(f"{int(n)} {status}" for status, n in
                                                         counts.items()) + "."))
    return Section("Convergence of the fixed-point iteration", "convergence", blocks)


_INTRO = ("The article's feedback iteration (9) is the affine map S_v ← θv − r (S_f − S_v): it "
          "converges iff r < 1, linearly with rate r, to the closed form S_v* = (θv − r S_f) / "
          "(1 − r). The predicted count is the number of steps r^k |S_v0 − S_v*| takes to reach "
          "the tolerance.")
_INTRO_K = ("With {k} via points the iteration is S_j ← S_j + (θ_j − S(t_j)) for every j at once "
            "(docs/model.md, section 13): an affine map whose matrix is upper triangular with "
            "diagonal r_j = P(t_j; next term), so it converges iff every r_j < 1, asymptotically "
            "with the largest rate max_j r_j, to the exact solution of the triangular system. "
            "The predicted count is the number of steps (max_j r_j)^n max_j |S_j0 − S_j*| takes "
            "to reach the tolerance (an estimate for k > 1: the coupling adds a transient).")


def _rates_table(fp: pd.DataFrame) -> pd.DataFrame:
    """Per fixed-point case: its status, every rate, the largest, predicted and observed
    iterations (rates to 6 digits, as the iteration counts depend on them)."""
    cols = [*rate_columns(fp), "r_max", "predicted_iterations", "iterations"]
    t = fp[[c for c in cols if c in fp]]
    return pd.concat([pd.DataFrame({"case": fp["series"].astype(str), "case_id": fp["case_id"],
                                    "status": fp["status"].astype(str)}),
                      cells(t, 6)], axis=1).reset_index(drop=True)


def _iterating(fp: pd.DataFrame) -> pd.DataFrame:
    """Fixed-point cases with a via point that ran the iteration (converged or not)."""
    return fp[fp["status"].isin(("converged", "diverged", "max-iter"))
              & np.isfinite(fp["r_max"].to_numpy(float))]


def _trace_sample(fp: pd.DataFrame) -> pd.DataFrame:
    """Up to :data:`MAX_TRACES` fixed-point cases, evenly spread over the sorted (largest) r."""
    d = _iterating(fp).sort_values("r_max", kind="stable")
    if len(d) <= MAX_TRACES:
        return d
    conv = d[d["status"].eq("converged")]
    other = d[~d["status"].eq("converged")]
    n_other = min(len(other), MAX_TRACES // 3 if len(conv) else MAX_TRACES)
    parts = [_spread(conv, MAX_TRACES - n_other), _spread(other, n_other)]
    return pd.concat(parts).sort_values("r_max", kind="stable")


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


def _via_traces_figure(sample: pd.DataFrame, traces: dict, k: int) -> MplFigure:
    """``k`` via points: a column per via point j, the trace's S_v[j] (top) and |residual[j]|
    (bottom, log) against the iteration; a case's lines share its colour (its largest rate)."""
    fig = MplFigure(figsize=(3.6 * k + 1.6, 6.4), layout="constrained")
    axs = fig.subplots(2, k, sharex=True, squeeze=False)
    norm = _norm(sample["r_max"].to_numpy(float))
    cmap = matplotlib.colormaps["viridis"]
    longest = 1
    for row in sample.itertuples(index=False):
        tr = traces.get(row.case_id)
        if tr is None:
            continue
        i = tr["i"].to_numpy(float)
        longest = max(longest, int(i.max()) if i.size else 1)
        ls = "-" if row.status == "converged" else "--"
        style = dict(color=cmap(norm(row.r_max)), lw=1.6, ls=ls)
        for j in range(k):
            s = tr[f"S_v[{j}]"].to_numpy(float)
            res = np.abs(tr[f"residual[{j}]"].to_numpy(float))
            ok, good = np.isfinite(s), np.isfinite(res) & (res > 0)
            label = f"{row.series}: max r_j = {row.r_max:.4g} ({row.status})" if j == 0 else None
            axs[0, j].plot(i[ok], s[ok], label=label, **style)
            axs[1, j].plot(i[good], res[good], **style)
    for j in range(k):  # named as the results' columns and the recording's traces
        r_j, t_j = (sample[f"{c}_{j}"].to_numpy(float) for c in ("r", "t_v"))
        axs[0, j].set_title(f"S_v[{j}] at t_v_{j} {_span(t_j)} s (r_{j} {_span(r_j)})",
                            fontsize=10)
        axs[1, j].set_title(f"|residual[{j}]| (log scale)", fontsize=10)
        axs[1, j].set_yscale("log")
        _clip_diverged(axs[0, j], sample, traces, f"S_v[{j}]")
        _clip_diverged(axs[1, j], sample, traces, f"residual[{j}]")
        for ax in axs[:, j]:
            if longest > 200:
                ax.set_xscale("symlog", linthresh=10)
        axs[1, j].set_xlabel("iteration i")
    axs[0, 0].set_ylabel("S_v[j] (deg)")
    axs[1, 0].set_ylabel("|S(t_v_j) − via_j| (deg)")
    handles, labels = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", fontsize=9,
               ncol=min(3, max(1, len(labels))), frameon=False)
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axs[:, -1].tolist(), label="max_j r_j")
    return fig


def _span(v: np.ndarray) -> str:
    """``= x`` or ``x .. y``: the values of one column over the drawn cases."""
    v = v[np.isfinite(v)]
    if not v.size:
        return "–"
    lo, hi = float(v.min()), float(v.max())
    return f"= {lo:.4g}" if f"{lo:.4g}" == f"{hi:.4g}" else f"{lo:.4g} .. {hi:.4g}"


def _clip_diverged(ax, sample: pd.DataFrame, traces: dict, column: str) -> None:
    """Scale an axis to the cases that did not diverge; the diverged ones leave it."""
    residual = column.startswith("residual")  # residual or residual[j]: |.| on a log axis
    div = sample["status"].eq("diverged").to_numpy()
    keep = [traces[c][column].to_numpy(float) for c in sample["case_id"][~div] if c in traces]
    keep = [np.abs(v) if residual else v for v in keep]  # a residual of either sign
    keep = [v[np.isfinite(v) & ((v > 0) if residual else True)] for v in keep]
    keep = [v for v in keep if v.size]
    if not div.any() or not keep:
        return
    lo, hi = min(float(v.min()) for v in keep), max(float(v.max()) for v in keep)
    if residual:
        ax.set_ylim(lo / 10.0, hi * 1e3)
    else:
        pad = 0.08 * (hi - lo) if hi > lo else 1.0
        ax.set_ylim(lo - pad, hi + pad)
    ax.text(0.98, 0.02 if not residual else 0.96,
            f"{int(div.sum())} diverged case(s) leave the axis", ha="right",
            va="bottom" if not residual else "top", transform=ax.transAxes, fontsize=9,
            color="0.25")


def _iterations_figure(fp: pd.DataFrame, k: int = 0) -> MplFigure:
    """Iterations against r (``k`` via points: against the largest rate ``r_max``)."""
    fig = MplFigure(figsize=(8.5, 5.0), layout="constrained")
    ax = fig.subplots()
    r = fp["r_max"].to_numpy(float)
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
    ax.set_xlabel("r = P(t_v; t_s, n, a)" if not k else "largest rate max_j r_j")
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
    ax.scatter(sel["r_max"].to_numpy(float), [ARTICLE_ITERATIONS[k] for k in sel["label"]], s=70,
               marker="D", color=rgb("williams"), edgecolors="black", lw=0.6, zorder=6,
               label="the article's printed count")
