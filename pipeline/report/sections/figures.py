"""The article's figures (paper runs): each figure's profiles, recomputed, against the baselines."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure
from matplotlib.lines import Line2D

from ...baselines.registry import BASELINES, METHODS, title
from ...baselines.registry import method as registry_method
from ...baselines.result import TRUSTED
from ...run.cases import case_profiles
from ...study.vias import via_count
from ...verdicts import case_verdicts, ends_moving
from ..blocks import UNBOUNDED_NOTE, Figure, Heading, Section, Table, Text, cells, fmt, short
from ..plots import png, rgb
from ..run import OK_STATUS, Run, fig_num, figure_cases, profile_inputs, via_points
from .sweeps import RATIO_CAVEAT

#: Baselines with a profile, in legend order (``optimal_path`` has a duration only).
PROFILE_BASELINES = tuple(name for name, m in BASELINES.items() if m.profile)
DERIVATIVES = (("position", "deg"), ("velocity", "deg/s"), ("acceleration", "deg/s²"),
               ("jerk", "deg/s³"))
#: TOPP-RA on the path and through the waypoints often coincide: one is dashed.
LINESTYLES = {"toppra_waypoints": (0, (5, 2))}
#: Methods whose sampled jerk is smooth; the jerk axis is scaled to them (TOPP-RA's is spiky).
SMOOTH_JERK = ("homotopy", "williams", "ruckig")


def section(run: Run) -> Section | None:
    cases = figure_cases(run.df)
    cases = cases[cases["status"].isin(OK_STATUS)]
    if cases.empty:
        return None
    _, recs = case_profiles(cases[profile_inputs(cases)], profile_baselines(run))
    by_id = {r.case_id: r for r in recs}
    blocks: list = [Text(
        "One figure per article figure (closed-form solution), laid out like the article: "
        "position, velocity, acceleration and jerk against time. Each method is drawn on its "
        "own time axis, from 0 to its own duration (in the legend); the dashed line is t_v, "
        "the black dots the waypoints. The profiles are recomputed with the installed library; "
        "the tables are the run's results. t_s / T is the homotopy's duration over the "
        "method's (above 1: the time-optimal baselines are faster under the homotopy's own "
        "peak |v| and |a|). " + RATIO_CAVEAT)]
    for row in cases.itertuples(index=False):
        rec = by_id.get(row.case_id)
        if rec is None:
            continue
        r = row._asdict()
        blocks.append(Heading(f"Figure {fig_num(r['label'])} ({r['label']})"))
        blocks += case_blocks(r, rec, run.baselines, r["label"], f"{r['label']}-profiles")
    return Section("The article's figures", "figures", blocks)


def case_blocks(r: dict, rec, baselines: list[str], name: str, figure: str) -> list:
    """One case's profile figure (every method that ran) and its table against the baselines.

    ``r`` is the case's results row, ``rec`` its recomputed
    :class:`pipeline.recording.CaseRecording`, ``name`` what the case is called in the report
    (a label or series name) and ``figure`` the figure's file name."""
    heading = case_title(r, name)
    notes = _baseline_notes(r, baselines, rec.profiles)
    fig = _profiles_figure(heading, rec.profiles, r, notes)
    caption = f"{heading}. Case `{r['case_id']}`."
    if notes:
        caption += " Not drawn: " + "; ".join(notes) + "."
    newer = [b for b in baselines if b in rec.profiles and r.get(f"{b}_status") not in TRUSTED]
    if newer:
        caption += (" Drawn although the run recorded a failure (the installed library "
                    f"solves it now): {', '.join(newer)}; its table row is the run's.")
    table = _summary_table(r, baselines)
    row = pd.DataFrame([r])
    verdict = case_verdicts(row, baselines).iloc[0]
    ends = [b for b in baselines if f"{b}_v_end" in r]
    moving = bool(ends and "v_end" in r and ends_moving(row, ends)[0])
    out = [Figure(figure, png(fig), caption, f"profiles of {name}"),
           Table(table, f"{name}: homotopy against the baselines (end state: v_end, a_end)",
                 ["warn" if verdict or moving else ""] + [""] * (len(table) - 1))]
    marks = ([f"The homotopy is {verdict}"] if verdict else []) + (
        [f"It ends moving (v_end {fmt(r['v_end'])} deg/s) where the baselines end at rest: "
         "its end state is not theirs"] if moving else [])
    if marks:
        out.append(Text("**⚠ " + ". ".join(marks) + ".**"))
    if any(str(v) == "unbounded" for v in table.to_numpy().ravel()):
        out.append(Text(UNBOUNDED_NOTE))
    return out


def profile_baselines(run: Run) -> dict:
    """The run's baselines that have a profile, as :func:`pipeline.run.cases.case_profiles` takes
    them."""
    return {b: True for b in PROFILE_BASELINES if b in run.baselines}


def case_title(r: dict, name: str) -> str:
    """The case's path (every waypoint) and shape, on one line."""
    vias = via_points(r)
    end = f"S_f {fmt(r['final'])}° at t_s {fmt(r['t_s'])} s"
    shape = f"n {fmt(r['n'], 6)}, a {fmt(r['a'], 6)}"
    if len(vias) == 1 and np.isfinite(r.get("via", np.nan)):
        path = f"q0 {fmt(r['q0'])}° → θv {fmt(vias[0][1])}° at t_v {fmt(vias[0][0])} s → {end}"
        shape += f", n_v {fmt(r['n_v'], 6)}, a_v {fmt(r['a_v'], 6)}"
    elif vias:  # k via points: their shapes are in the series name and the table
        path = " → ".join([f"q0 {fmt(r['q0'])}°", *(f"θ{j + 1} {fmt(q)}° at t_{j + 1} {fmt(t)} s"
                                                     for j, (t, q) in enumerate(vias)), end])
    else:
        path = f"q0 {fmt(r['q0'])}° → {end}"
    return f"{name}: {path}; {shape}"


def _baseline_notes(r: dict, baselines: list[str], profiles: dict) -> list[str]:
    """Why a requested baseline has no curve (its recomputed or stored status)."""
    notes = []
    for b in baselines:
        if b in PROFILE_BASELINES and b not in profiles:
            status = str(r.get(f"{b}_status") or "no profile")
            notes.append(f"{b} ({short(status, 70)})")
    return notes


def _profiles_figure(heading: str, profiles: dict, r: dict, notes: list[str]) -> MplFigure:
    """Four stacked panels (position, velocity, acceleration, jerk) of every method."""
    fig = MplFigure(figsize=(9.0, 10.5), layout="constrained")
    axs = fig.subplots(4, 1, sharex=True)
    handles = []
    jerk_scale = 0.0
    for method in [m for m in METHODS if m in profiles]:
        t, Y = profiles[method]
        lw = 2.4 if method == "homotopy" else 1.6
        ls = LINESTYLES.get(method, "-")
        for k, ax in enumerate(axs):
            ax.plot(t, Y[k], color=rgb(method), lw=lw, ls=ls,
                    zorder=3 if method == "homotopy" else 2)
        if method in SMOOTH_JERK:
            jerk_scale = max(jerk_scale, float(np.nanmax(np.abs(Y[3]))))
        handles.append(Line2D([], [], color=rgb(method), lw=lw, ls=ls,
                              label=f"{title(method)}: {t[-1]:.3f} s"))
    _clip_jerk(axs[3], profiles, jerk_scale)
    vias = via_points(r)
    wp_t = [0.0, *(t for t, _ in vias), r["t_s"]]
    wp_q = [r["q0"], *(q for _, q in vias), r["final"]]
    axs[0].plot(wp_t, wp_q, "o", color="black", ms=6, zorder=5)
    handles.append(Line2D([], [], marker="o", ls="", color="black", label="waypoints"))
    for t, _ in vias:
        for ax in axs:
            ax.axvline(t, color="0.35", ls="--", lw=1.0, zorder=1)
    if vias:
        times = ", ".join(fmt(t) for t, _ in vias)
        label = f"t_v = {times} s" if len(vias) == 1 else f"t_1 .. t_{len(vias)} = {times} s"
        handles.append(Line2D([], [], color="0.35", ls="--", lw=1.0, label=label))
    for k, (ax, (name, unit)) in enumerate(zip(axs, DERIVATIVES, strict=True)):
        ax.set_ylabel(f"{name} ({unit})")
        if k:  # not on the position panel: it would stretch its range to 0
            ax.axhline(0.0, color="0.6", lw=0.6, zorder=0)
    axs[-1].set_xlabel("time (s)")
    axs[-1].set_xlim(left=0.0)
    for note in notes:
        handles.append(Line2D([], [], ls="", label=f"not drawn: {short(note, 60)}"))
    fig.suptitle(short(heading, 110), fontsize=12)
    fig.legend(handles=handles, loc="outside lower center", ncol=2, frameon=False)
    return fig


def _clip_jerk(ax, profiles: dict, scale: float) -> None:
    """Scale the jerk axis to the smooth methods; say by how much TOPP-RA's exceeds it."""
    if not (scale > 0 and np.isfinite(scale)):
        return
    over = []
    for m, (_, Y) in profiles.items():
        peak = float(np.nanmax(np.abs(Y[3])))
        if m not in SMOOTH_JERK and peak > 1.15 * scale:
            over.append(f"{title(m)}: peak {peak:.3g}")
    ax.set_ylim(-1.15 * scale, 1.15 * scale)
    if over:
        ax.text(0.01, 0.97, "clipped: " + "; ".join(over) + " deg/s³", transform=ax.transAxes,
                va="top", ha="left", fontsize=8.5, color="0.25",
                bbox=dict(boxstyle="round", fc="white", ec="0.8", alpha=0.85))


def _summary_table(r: dict, baselines: list[str]) -> pd.DataFrame:
    """Rows: methods; columns: status, duration, t_s / T, overshoot, peaks, continuity (at
    t_v; with ``k`` via points the weakest and, for the homotopy, the class at each t_j)."""
    k = via_count(r)
    head = ["method", "status", "duration (s)", "t_s / T", "overshoot (deg)", "peak |v| (deg/s)",
            "peak |a| (deg/s²)", "peak |j| (deg/s³)",
            "continuity at t_v" if not k else "continuity (weakest t_j)"]
    head += [f"continuity at t_{j + 1}" for j in range(k)]
    head += ["v_end (deg/s)", "a_end (deg/s²)"]
    rows = [["homotopy", r["status"], r["t_s"], 1.0, r.get("overshoot"), r.get("v_peak"),
             r.get("a_peak"), r.get("j_peak"), r.get("continuity"),
             *(r.get(f"continuity_{j}") for j in range(k)), r.get("v_end"), r.get("a_end")]]
    for b in baselines:
        status = str(r.get(f"{b}_status") or "")
        own = registry_method(b).ratio is not None  # a fixed-time baseline's ratio is of peaks
        rows.append([b, short(status, 60), r.get(f"{b}_duration"),
                     None if own else r.get(f"{b}_ratio"),
                     *(r.get(f"{b}_{c}") for c in ("overshoot", "v_peak", "a_peak", "j_peak",
                                                   "continuity")), *([None] * k),
                     r.get(f"{b}_v_end"), r.get(f"{b}_a_end")])
    return cells(pd.DataFrame(rows, columns=head))
