"""Baselines of any run: per baseline how often it ran, t_s / T* in distribution, where it beats
the homotopy, and the profiles of representative cases against every baseline."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from matplotlib.ticker import MaxNLocator

from ...baselines.registry import BASELINES
from ...baselines.result import TRUSTED
from ...run.cases import case_profiles
from ...study.vias import via_count
from ..blocks import Figure, Heading, Section, Table, Text, fmt, short
from ..plots import png, rgb
from ..run import OK_STATUS, Run, case_words, figure_cases, one_per_case, profile_inputs
from . import fixed_times
from .figures import case_blocks, profile_baselines
from .results import reference_ratio, trusted_ratio
from .sweeps import RATIO_CAVEAT

__all__ = ["section", "SMALL_RUN", "EXAMPLES", "representatives"]

#: A run of at most this many solved cases has every case's profiles drawn.
SMALL_RUN = 6
#: Cases named per "faster on" list.
EXAMPLES = 5
#: Ratios within this of 1 count as the same duration (Williams runs at the homotopy's times).
SAME = 1e-9


def section(run: Run) -> Section | None:
    names = run.baselines
    if not names:
        return None
    df = one_per_case(run.df)  # the closed form and the iteration of a case: one case
    many = case_words(run)[1]
    blocks: list = [Text(
        "Each baseline that ran, against the homotopy. t_s / T is the homotopy's duration over "
        "the baseline's (above 1: the baseline is faster; the time-optimal baselines run under "
        "the homotopy's own peak |v|, |a|); it is counted only where the baseline's duration "
        f"is trusted (status {' or '.join(TRUSTED)}). " + RATIO_CAVEAT)]
    timed = [b for b in names if b not in fixed_times.FIXED_TIME]
    if timed:
        blocks.append(Table(_summary(df, timed), "Baselines: trusted durations and t_s / T"))
    with_ratio = [b for b in names if np.isfinite(trusted_ratio(df, b)).any()]
    if with_ratio:
        blocks.append(Figure("ratio-histogram", png(_histograms(df, with_ratio, many)),
                             f"Distribution of t_s / T per baseline over the {many} with a "
                             "trusted duration; dashed: t_s / T = 1 (the same duration)."))
    for b in names:
        blocks.append(Heading(BASELINES[b].title + f" (`{b}`)"))
        where = "" if b in fixed_times.FIXED_TIME else " " + _where(df, b, many)
        blocks.append(Text(f"**What it is:** {BASELINES[b].description}." + where))
    picks = representatives(run)
    blocks += _profiles(run, picks)
    blocks += fixed_times.blocks(run, _named(run, picks))
    return Section("Baselines", "baselines", blocks)


def _named(run: Run, picks: list[tuple[int, str]]) -> int | None:
    """The case the fixed-times part draws: the first the study names in ``[report] cases``."""
    return next((i for i, why in picks if "named in the study" in why), None)


def _summary(df: pd.DataFrame, names: list[str]) -> pd.DataFrame:
    rows = []
    for b in names:
        r = trusted_ratio(df, b)
        ok = r[np.isfinite(r)]
        rows.append([b, BASELINES[b].title, f"{ok.size} of {len(df)}",
                     *(fmt(f(ok), 5) if ok.size else "–" for f in (np.min, np.median, np.max)),
                     str(int((ok > 1 + SAME).sum())), str(int((ok < 1 - SAME).sum()))])
    return pd.DataFrame(rows, columns=["baseline", "method", "trusted", "t_s / T min", "median",
                                       "max", "baseline faster", "homotopy faster"])


def _listed(df: pd.DataFrame, sel: np.ndarray) -> str:
    names = df["series"].to_numpy(object)[sel]
    shown = ", ".join(f"`{short(n, 50)}`" for n in names[:EXAMPLES])
    return shown + (f" and {len(names) - EXAMPLES} more" if len(names) > EXAMPLES else "")


def _where(df: pd.DataFrame, b: str, many: str = "cases") -> str:
    """Where baseline ``b`` beats the homotopy and where not, in words."""
    r = trusted_ratio(df, b)
    ok = np.isfinite(r)
    if not ok.any():
        status = df[f"{b}_status"].astype(str).value_counts()
        return (f"No trusted duration on any of the {len(df)} {many} (statuses: "
                + ", ".join(f"{short(s, 50)} ×{int(k)}" for s, k in status.head(3).items()) + ").")
    faster, slower = ok & (r > 1 + SAME), ok & (r < 1 - SAME)
    same = ok & ~faster & ~slower
    parts = [f"Trusted on {int(ok.sum())} of {len(df)} {many}."]
    if faster.any():
        k = int(np.nanargmax(np.where(faster, r, np.nan)))
        parts.append(f"Faster than the homotopy on {int(faster.sum())} (t_s / T up to "
                     f"{fmt(r[k], 5)}, on `{short(df['series'].iloc[k], 50)}`).")
    if slower.any():
        parts.append(f"Slower than the homotopy on {int(slower.sum())}: {_listed(df, slower)}.")
    if same.any():
        parts.append(f"The same duration on {int(same.sum())}"
                     + (" (it runs at the homotopy's times)." if same.all() else "."))
    if int((~ok).sum()):
        parts.append(f"No trusted duration on {int((~ok).sum())}: {_listed(df, ~ok)}.")
    return " ".join(parts)


def _histograms(df: pd.DataFrame, names: list[str], many: str = "cases") -> MplFigure:
    """One histogram of t_s / T per baseline, side by side (at most 3 a row)."""
    ncols = min(3, len(names))
    nrows = math.ceil(len(names) / ncols)
    fig = MplFigure(figsize=(4.2 * ncols, 3.4 * nrows), layout="constrained")
    axs = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, b in zip(axs, names, strict=False):
        v = trusted_ratio(df, b)
        v = v[np.isfinite(v)]
        lo, hi = float(v.min()), float(v.max())
        bins = (np.linspace(lo - 0.01, hi + 0.01, 11) if hi - lo < 1e-6 else
                min(50, max(10, int(np.sqrt(v.size)))))
        ax.hist(v, bins=bins, color=rgb(b), alpha=0.55, edgecolor=rgb(b))
        ax.axvline(1.0, color="0.3", ls="--", lw=1.0)
        ax.set_title(f"{b}: median {np.median(v):.4g}, {v.size} {many}", fontsize=10.5)
        ax.set_xlabel("t_s / T (1: the same duration)")
        ax.set_ylabel(many)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    for ax in axs[len(names):]:
        ax.set_visible(False)
    return fig


# ---------------------------------------------------------------------------------------------
# Representative cases


def _solved(run: Run) -> pd.DataFrame:
    """Solved cases, the closed form's where the run also iterated (the same trajectory)."""
    df = run.df[run.df["status"].isin(OK_STATUS)]
    if df["method"].nunique() > 1 and df["method"].eq("closed-form").any():
        df = df[df["method"].eq("closed-form")]
    return df


def representatives(run: Run) -> list[tuple[int, str]]:
    """``(row index, why)`` of the cases whose profiles are drawn: every solved case of a small
    run, else the best, median and worst t_s / T* against the reference baseline; then the
    cases the study names in ``[report] cases``."""
    df = _solved(run)
    out: dict[int, str] = {}
    if run.kind != "paper":  # the article's figures are drawn in their own section
        if len(df) <= SMALL_RUN:
            out.update((i, "") for i in df.index)
        else:
            ref = reference_ratio(run)
            if ref is not None:
                r = pd.Series(trusted_ratio(df, ref), index=df.index).dropna()
                r = r.sort_values(kind="stable")
                if len(r):
                    picks = ((r.index[0], f"smallest t_s / T against {ref}"),
                             (r.index[(len(r) - 1) // 2], f"median t_s / T against {ref}"),
                             (r.index[-1], f"largest t_s / T against {ref}"))
                    for i, why in picks:
                        out.setdefault(i, why)
    named = run.study.report.get("cases", []) if run.study is not None else []
    for entry in named:
        for source in (df, run.df):  # solved first: a label may name several cases
            hit = source.index[(source["label"] == entry) | (source["case_id"] == entry)
                               | (source["series"] == entry)]
            if len(hit):
                i, why = int(hit[0]), f"named in the study: `{entry}`"
                out[i] = f"{out[i]}; {why}" if out.get(i) else why
                break
    return list(out.items())


def _profiles(run: Run, picks: list[tuple[int, str]]) -> list:
    picks = [(i, why) for i, why in picks if run.df.loc[i, "status"] in OK_STATUS]
    if not picks:
        return []
    cases = run.df.loc[[i for i, _ in picks]]
    _, recs = case_profiles(cases[profile_inputs(cases)], profile_baselines(run))
    by_id = {r.case_id: r for r in recs}
    small = all(not why for _, why in picks)
    k = via_count(run.df.columns)
    blocks: list = [Heading("Profiles of representative cases"), Text(
        ("Every case of the run" if small else "The cases with the smallest (nearest "
         "time-optimal), the median and the largest t_s / T, and those the study names in "
         "`[report] cases`,")
        + " against every baseline with a profile: position, velocity, acceleration and jerk, "
        "each method on its own time axis (its duration in the legend); "
        + ("the dashed line is t_v." if not k else f"the dashed lines are the via times t_1 .. "
           f"t_{k}, the black dots every waypoint.")
        + " Profiles are recomputed with the installed library; the tables are the run's."
        + (" The article's figures are in their own section." if run.kind == "paper" else ""))]
    skip = set(figure_cases(run.df)["case_id"]) if run.kind == "paper" else set()
    for k, (i, why) in enumerate(picks):
        r = run.df.loc[i].to_dict()
        rec = by_id.get(r["case_id"])
        if rec is None or r["case_id"] in skip:
            continue
        name = str(r["series"])
        blocks.append(Heading(name + (f" ({why})" if why else "")))
        blocks += case_blocks(r, rec, run.baselines, name, f"case-{k + 1}-profiles")
    return blocks
