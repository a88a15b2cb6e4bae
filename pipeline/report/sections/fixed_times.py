"""Fixed times: how far each motion is from the least possible peaks through the same waypoints
at the same times (the fixed-time baselines ``least_velocity``, ``least_acceleration``,
``least_jerk`` and the minimum-jerk spline ``min_jerk``), for any run that has their columns.

Their ``<name>_ratio`` is the homotopy's peak over the certified lower bound (``>= 1``; ``inf``
where the homotopy is outside the bound's class: its velocity or acceleration jumps), and for
``min_jerk`` the homotopy's integral of j² over the spline's; never a t_s / T.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from matplotlib.ticker import MaxNLocator

from ...baselines.registry import title
from ...baselines.result import TRUSTED
from ...run.cases import case_profiles
from ...verdicts import angle_unit
from ..blocks import Figure, Heading, Table, Text, cells, fmt
from ..plots import png, rgb
from ..run import OK_STATUS, Run, case_words, one_per_case, profile_inputs, via_points

__all__ = ["BOUNDS", "MIN_JERK", "FIXED_TIME", "present", "ratio", "distance_text", "blocks",
           "bound_lines", "MAX_ROWS"]

#: The least-peak baselines: name -> (the homotopy's metric it bounds, short name, words).
BOUNDS = {"least_velocity": ("v_peak", "|v|", "peak velocity"),
          "least_acceleration": ("a_peak", "|a|", "peak acceleration"),
          "least_jerk": ("j_peak", "|j|", "peak jerk")}
#: The minimum-jerk spline: its ratio is of the integral of squared jerk.
MIN_JERK = "min_jerk"
FIXED_TIME = (*BOUNDS, MIN_JERK)
#: Rows of the per-case table.
MAX_ROWS = 60
#: The derivative each least-peak motion bounds, as a profile row (1: v, 2: a, 3: j).
_ORDER = {"least_velocity": 1, "least_acceleration": 2, "least_jerk": 3}
_PANELS = (("position", "deg"), ("velocity", "deg/s"), ("acceleration", "deg/s²"),
           ("jerk", "deg/s³"))


def present(df: pd.DataFrame) -> list[str]:
    """The fixed-time baselines with columns in the results, in :data:`FIXED_TIME` order."""
    return [b for b in FIXED_TIME if f"{b}_ratio" in df and f"{b}_status" in df]


def ratio(df: pd.DataFrame, b: str) -> np.ndarray:
    """``<b>_ratio`` where both the homotopy and the bound are trusted, NaN elsewhere
    (``inf`` stays: the homotopy outside the bound's class)."""
    ok = (df["status"].isin(OK_STATUS) & df[f"{b}_status"].astype(str).isin(TRUSTED)).to_numpy()
    return np.where(ok, df[f"{b}_ratio"].to_numpy(float), np.nan)


def _factor(x: float) -> str:
    if np.isinf(x):
        return "unbounded"
    return f"{x:.3g}x" if x < 10 else f"{x:.0f}x"


def _cell(x: float) -> str:
    """A ratio's table cell: 4 digits and "x", "unbounded", or an en dash (no value)."""
    if np.isnan(x):
        return "–"
    return "unbounded" if np.isinf(x) else f"{fmt(x)}x"


def distance_text(r: dict) -> str:
    """A row's distance to the bounds, ``"|v| 2.01x, |a| 2.56x the least possible at these
    times; ∫j² 5.1x the minimum-jerk spline's; |j| unbounded (a jump at a via time)"`` ("" without
    them)."""
    df = pd.DataFrame([r])
    values = {name: ratio(df, b)[0] for b, (_, name, _) in BOUNDS.items() if b in present(df)}
    if MIN_JERK in present(df):
        values["∫j²"] = ratio(df, MIN_JERK)[0]
    finite = {k: v for k, v in values.items() if np.isfinite(v)}
    peaks = [f"{k} {_factor(v)}" for k, v in finite.items() if k != "∫j²"]
    parts = [", ".join(peaks) + " the least possible at these times"] if peaks else []
    if "∫j²" in finite:
        parts.append(f"∫j² {_factor(finite['∫j²'])} the minimum-jerk spline's")
    unbounded = [k for k, v in values.items() if np.isinf(v)]
    if unbounded:
        parts.append(" and ".join(unbounded) + " unbounded (a jump at a via time)")
    return "; ".join(parts)


def bound_lines(ax, df: pd.DataFrame, metric: str, axis: str) -> None:
    """The certified lower bounds on ``metric`` (``j_peak`` ...) of the rows ``df`` as lines on
    ``ax`` (``axis`` ``"x"``: vertical, ``"y"``: horizontal), one per distinct value."""
    for b, (m, name, _) in BOUNDS.items():
        if m != metric or f"{b}_bound" not in df:
            continue
        values = df[f"{b}_bound"].to_numpy(float)
        values = np.unique(np.round(values[np.isfinite(values) & (values > 0)], 9))
        for k, v in enumerate(values):
            line = ax.axvline if axis == "x" else ax.axhline
            line(v, color=rgb(b), ls="--", lw=1.2,
                 label=f"least {name} possible ({fmt(v)})" if k == 0 else None)


def blocks(run: Run, representative: int | None = None) -> list:
    """The "fixed times" part of the baselines section (none without its columns):
    per case the peak ratios and the min-jerk peaks, their distributions, the least-peak
    motions of one case drawn with the homotopy's, and what it means in one sentence."""
    names = present(run.df)
    if not names:
        return []
    df = one_per_case(run.df[run.df["role"] != "front"] if "role" in run.df else run.df)
    many = case_words(run)[1]
    out: list = [Heading("Fixed times: the least possible peaks at the same times"), Text(
        "At the homotopy's own waypoints and times (its t_v and t_s, starting at rest, meeting "
        "its end conditions), the least possible peak |v|, |a|, |j| of any motion through them "
        "is a certified lower bound (a feasible motion and a dual point, gap at most the "
        "status's). Each ratio is the homotopy's peak over that bound (at least 1; "
        "\"unbounded\" where the homotopy's velocity or acceleration jumps at a via time, "
        "outside the bound's class); `min_jerk` is the spline of least integral of j² at rest at "
        "both ends, its ratio the homotopy's integral of j² over the spline's.")]
    out.append(Text("**" + meaning(df, names) + "**"))
    out.append(Table(_per_case(df, names), "Fixed times per case: the homotopy's peaks, the "
                                            "bounds and their ratios; the minimum-jerk "
                                            "spline's peaks"
                     + (f" (the first {MAX_ROWS} {many})" if len(df) > MAX_ROWS else "")))
    with_values = [b for b in names if np.isfinite(ratio(df, b)).any()]
    if with_values:
        out.append(Figure("fixed-time-ratios", png(_histograms(df, with_values, many)),
                          "Distribution of each ratio (the homotopy's over the least possible; "
                          "min_jerk: of the integral of j²) over the cases with a trusted "
                          "bound; unbounded ratios are counted in the titles, not drawn."))
    out += _profiles(run, df, names, representative)
    return out


def meaning(df: pd.DataFrame, names: list[str]) -> str:
    """One plain sentence on what the ratios mean for the study."""
    parts, unbounded = [], []
    for b in names:
        r = ratio(df, b)
        finite = r[np.isfinite(r)]
        word = BOUNDS[b][2] if b in BOUNDS else "integral of squared jerk"
        if finite.size:
            med = float(np.median(finite))
            parts.append(f"{_factor(med)} lower {word}"
                         + (f" (median of {finite.size}; up to {_factor(float(finite.max()))})"
                            if finite.size > 1 else ""))
        n_inf = int(np.isinf(r).sum())
        if n_inf:
            unbounded.append(f"{word} on {n_inf}")
    if not parts and not unbounded:
        return "No case has a trusted fixed-time bound."
    text = "At these waypoints and times a motion exists with " + ", ".join(parts) + (
        " than the homotopy's" if parts else "")
    if unbounded:
        text += ("; the homotopy's is unbounded (a jump at a via time) for "
                 + ", ".join(unbounded) + " cases")
    return text[0].upper() + text[1:] + "."


def _per_case(df: pd.DataFrame, names: list[str]) -> pd.DataFrame:
    d = df.head(MAX_ROWS)
    out = pd.DataFrame({"case": d["series"].astype(str)}, index=d.index)
    for b in names:
        if b in BOUNDS:
            metric, name, _ = BOUNDS[b]
            out[f"peak {name}"] = cells(d[[metric]])[metric]
            bound = d[f"{b}_bound"] if f"{b}_bound" in d else d.get(f"{b}_{metric}")
            out[f"least peak {name}"] = [fmt(v) for v in np.asarray(bound, float)]
            out[f"{name} ratio"] = [_cell(x) for x in ratio(d, b)]
            out[f"{b} status"] = d[f"{b}_status"].astype(str).str.slice(0, 40)
        else:
            for m, name in (("v_peak", "|v|"), ("a_peak", "|a|"), ("j_peak", "|j|")):
                if f"{b}_{m}" in d:
                    out[f"min-jerk peak {name}"] = cells(d[[f"{b}_{m}"]])[f"{b}_{m}"]
            out["∫j² ratio"] = [_cell(x) for x in ratio(d, b)]
    return out.reset_index(drop=True)


def _histograms(df: pd.DataFrame, names: list[str], many: str = "cases") -> MplFigure:
    fig = MplFigure(figsize=(3.4 * len(names), 3.0), layout="constrained")
    axs = np.atleast_1d(fig.subplots(1, len(names)))
    for ax, b in zip(axs, names, strict=True):
        r = ratio(df, b)
        v = r[np.isfinite(r)]
        n_inf = int(np.isinf(r).sum())
        ax.hist(v, bins=min(40, max(8, int(np.sqrt(v.size)))), color=rgb(b), alpha=0.6,
                edgecolor=rgb(b))
        ax.axvline(1.0, color="0.3", ls="--", lw=1.0)
        word = BOUNDS[b][1] if b in BOUNDS else "∫j²"
        ax.set_title(f"{word}: median {np.median(v):.3g}"
                     + (f", {n_inf} unbounded" if n_inf else ""), fontsize=10)
        ax.set_xlabel("homotopy / least" if b in BOUNDS else "homotopy / min-jerk")
        ax.set_ylabel(many)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    return fig


def _profiles(run: Run, df: pd.DataFrame, names: list[str], representative) -> list:
    """The least-peak motions of one case (the study's first named or representative one, else
    the median |j| ratio's) drawn with the homotopy's, each on the derivative it bounds."""
    solved = df[df["status"].isin(OK_STATUS)]
    if solved.empty:
        return []
    i = representative if representative in solved.index else _median_case(solved, names)
    case = run.df.loc[[i]]
    _, recs = case_profiles(case[profile_inputs(case)], dict.fromkeys(names, True))
    if not recs:
        return []
    profiles = recs[0].profiles
    name = str(df.loc[i, "series"])  # one name a case (without its solver)
    fig = MplFigure(figsize=(9.0, 9.0), layout="constrained")
    axs = fig.subplots(4, 1, sharex=True)
    for k, (ax, (panel, unit)) in enumerate(zip(axs, _PANELS, strict=True)):
        drawn = ["homotopy", *(b for b in names if _ORDER.get(b) == k or b == MIN_JERK or not k)]
        for m in drawn:
            if m not in profiles:
                continue
            t, Y = profiles[m]
            ax.plot(t, Y[k], color=rgb(m), lw=2.2 if m == "homotopy" else 1.5, label=title(m))
        for b in names:
            if _ORDER.get(b) == k and f"{b}_bound" in case:
                v = float(case[f"{b}_bound"].iloc[0])
                if np.isfinite(v):
                    for s in (1, -1):
                        ax.axhline(s * v, color=rgb(b), ls=":", lw=1.0)
        ax.set_ylabel(f"{panel} ({unit.replace('deg', angle_unit(case))})")
        ax.legend(fontsize=8, loc="upper right")
    r = case.iloc[0]
    vias = via_points(r.to_dict())
    axs[0].plot([0.0, *(t for t, _ in vias), r["t_s"]], [r["q0"], *(q for _, q in vias),
                r["final"]], "o", color="black", ms=5, zorder=5)
    axs[-1].set_xlabel("time (s)")
    fig.suptitle(f"{name}: the homotopy against the least-peak motions at its times")
    return [Figure("fixed-time-profiles", png(fig),
                   f"{name}: each least-peak motion on the derivative it bounds (dotted: ± the "
                   "certified bound; every motion on the position panel, the black dots the "
                   "waypoints) and the minimum-jerk spline on every panel, with the "
                   "homotopy's profiles (the jerk of a motion whose acceleration jumps is drawn "
                   "between its jumps).", f"least-peak profiles of {name}")]


def _median_case(df: pd.DataFrame, names: list[str]) -> int:
    """The case of the median finite ratio of the highest derivative that has one (|j|, else
    |a|, else |v|), else the first; among the cases through a via point where there are any
    (a point-to-point case shows no via time)."""
    if "via" in df and df["via"].notna().any():
        df = df[df["via"].notna()]
    for b in ("least_jerk", "least_acceleration", "least_velocity"):
        if b in names:
            r = pd.Series(ratio(df, b), index=df.index)
            r = r[np.isfinite(r)].sort_values(kind="stable")
            if len(r):
                return int(r.index[(len(r) - 1) // 2])
    return int(df.index[0])
