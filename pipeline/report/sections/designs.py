"""Design runs (single joint): each problem's reference shapes, best design and Pareto front."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure as MplFigure

from ...core.domain import INPUTS
from ...run.cases import case_profiles
from ...study.vias import component, via_count
from ...verdicts import angle_unit, case_verdicts
from ..blocks import UNBOUNDED_NOTE, Figure, Heading, Section, Table, Text, cells, fmt
from ..plots import axis_label, png
from ..run import OK_STATUS, Run, profile_inputs
from .figures import case_blocks, profile_baselines
from .fixed_times import bound_lines, distance_text, present

__all__ = ["section", "goal_text", "status_text", "shape_columns", "BEST"]

_LEVEL = {"C0": 0, "C1": 1, "C2": 2}
#: The columns of a design's row after its shapes.
_DESIGN_COLS = ("t_s", "overshoot", "v_peak", "a_peak", "j_peak", "continuity", "v_end", "a_end",
                "optimal_path_ratio", "toppra_path_ratio")
#: What a design that meets its goals is: the best of the homotopy's family (its shapes), not
#: the best motion (the baselines and the fixed-time bounds say how far that is).
BEST = "best of the homotopy's shapes for the goals"


def shape_columns(df) -> list[str]:
    """The shape inputs of a run's rows: ``n, a, n_v, a_v``, with ``k`` via points every via
    term's own ``n_v_<j>, a_v_<j>`` (one pair per via point)."""
    k = via_count(df.columns)
    if not k:
        return ["n", "a", "n_v", "a_v"]
    return ["n", "a", *(component(key, j) for j in range(k) for key in ("n_v", "a_v"))]


def status_text(r) -> str:
    """A design's status in words: :data:`BEST` (and its distance to the fixed-time bounds
    where the run has them), or why it is infeasible."""
    if r["design_status"] != "optimal":
        return str(r["design_status"])
    distance = distance_text(dict(r))
    return BEST + (f" ({distance})" if distance else "")


def _dominating(front: pd.DataFrame, ref: pd.Series, objectives: list[str]) -> pd.Series | None:
    """The front point that dominates ``ref`` on ``objectives`` with the largest smallest
    relative margin, or None."""
    F = front[objectives].to_numpy(float)
    r = ref[objectives].to_numpy(float)
    dom = np.all(F <= r, axis=1) & np.any(F < r, axis=1)
    if not dom.any():
        return None
    with np.errstate(invalid="ignore", divide="ignore"):
        margin = np.min((r - F) / np.maximum(np.abs(r), 1e-12), axis=1)
    k = np.flatnonzero(dom)[np.argmax(np.where(dom, margin, -np.inf)[dom])]
    return front.iloc[k]


def section(run: Run) -> Section:
    """Design studies (single joint): each problem's reference, best design and front."""
    df = run.df
    blocks: list = [Text(
        "Each problem's shapes were designed for the goals of its `[design]` table "
        "(`pipeline.design`): closed-form rules where a goal fixes parameters (C1, C2 at t_v; "
        "rest at t_s), differential evolution or NSGA-II over the rest, every candidate "
        "pole-free by construction. Continuity is the class measured on the final trajectory "
        "(jumps at most 1e-4 of the peak count as zero), so a C1 design can measure C2. "
        "`reference` rows are the shapes given in the study (the article's). Peak jerk and "
        "peak acceleration are taken on each side of t_v: a C0 trajectory's velocity jump (an "
        "unbounded acceleration) and a C1 trajectory's acceleration jump are not in them, so "
        "compare peaks within one continuity class; across classes the higher class is the "
        "smoother motion even with a larger peak.")]
    rows, figs, shown = [], [], set()
    verdicts = (case_verdicts(df[df["role"] != "front"], run.baselines)
                if {"williams", "min_jerk"} & set(run.baselines) else None)
    for pid, g in df.groupby("problem_id", sort=False):
        first = g.iloc[0]
        best = g[g["role"] == "design"]
        ref = g[g["role"] == "reference"]
        label = first.get("label", "") or pid
        if len(ref):  # the same shapes under other goals: shown once
            key = (label, *ref[list(INPUTS)].iloc[0].tolist())
            ref = ref.iloc[:0] if key in shown else ref
            shown.add(key)
        for role, part in (("reference", ref), ("design", best)):
            if len(part):
                r = part.iloc[0]
                goals = "as given" if role == "reference" else goal_text(first)
                status = status_text(r) if role == "design" else distance_text(dict(r))
                rows.append({"problem": label, "goals": goals, "role": role, "status": status,
                             **{c: r[c] for c in (*shape_columns(df), *_DESIGN_COLS)
                                if c in g}})
                if verdicts is not None:
                    rows[-1]["verdict"] = verdicts[part.index[0]]
        if len(best) and best["design_status"].iloc[0] != "optimal":
            blocks.append(Text(f"**{label}, {goal_text(first)}: infeasible.** "
                               + str(best["design_message"].iloc[0])))
    table = pd.DataFrame(rows)
    blocks.append(Table(cells(table), "References and best designs (for a front: the point "
                                       "with the smallest first objective): the shapes (every "
                                       "via term's own with several via points), status, "
                                       "peaks and end state"))
    blocks.append(Text(f"A design's status `{BEST}` means it met the goals and is the best "
                       "the search found within the homotopy's family of shapes; it says "
                       "nothing about other motions: the baselines (and, where the run has "
                       "them, the least possible peaks at the same times) say how far the best "
                       "motion is."))
    if any(str(v) == "unbounded" for v in cells(table).to_numpy().ravel()):
        blocks.append(Text(UNBOUNDED_NOTE))
    if "front_index" in df and df["role"].eq("front").any():
        blocks += _against_reference(df)
        bounds = " Dashed lines: the least possible peaks at the same times." if present(df) else ""
        figs.append(Figure("design-fronts", png(_fronts_figure(df)),
                           "Pareto fronts per problem and continuity class (log scales); stars: "
                           "the reference shapes, at their measured continuity." + bounds))
    return Section("Designs", "designs", blocks + figs + _profiles(run))


def _profiles(run: Run) -> list:
    """Every best design's profiles against every baseline the study asked for, and its table
    (the references are in the table above)."""
    df = run.df
    best = df[(df["role"] == "design") & df["status"].isin(OK_STATUS)]
    if best.empty:
        return []
    _, recs = case_profiles(best[profile_inputs(best)], profile_baselines(run))
    by_id = {r.case_id: r for r in recs}
    out: list = [Heading("Profiles of the designs"), Text(
        "Each best design (the homotopy with the designed shapes) against every baseline the "
        "study asked for, each method on its own time axis; recomputed with the installed "
        "library, the tables are the run's.")]
    for k, (_, row) in enumerate(best.iterrows()):
        rec = by_id.get(row["case_id"])
        if rec is None:
            continue
        r = row.to_dict()
        name = f"{r.get('label') or r['problem_id']}, {goal_text(r)}"
        out.append(Heading(name))
        out += case_blocks(r, rec, run.baselines, name, f"design-{k + 1}-profiles")
    return out


def goal_text(r) -> str:
    parts = [f"continuity {r['design_continuity']}"]
    if r["design_rest"] != "none":
        parts.append(f"rest {r['design_rest']}")
    if bool(r["design_no_overshoot"]):
        parts.append("no overshoot")
    parts += [f"{k} ≤ {r[f'design_{k}']:g}" for k in ("v_max", "a_max", "j_max")
              if np.isfinite(float(r[f"design_{k}"]))]
    what = str(r["design_objective"]).replace(",", " vs ")
    return ", ".join(parts) + ("; front of " if "," in str(r["design_objective"])
                               else "; minimise ") + what


def _against_reference(df: pd.DataFrame) -> list:
    """Per reference: the front point dominating it at its own continuity and at C2."""
    out, rows = [], []
    refs = df[df["role"] == "reference"].drop_duplicates(subset=["label", *INPUTS])
    for _, ref in refs.iterrows():
        same = df[(df["label"] == ref["label"]) & (df["role"] == "front")]
        for _, g in same.groupby("problem_id", sort=False):
            level = g["design_continuity"].iloc[0]
            if _LEVEL.get(level, -1) < _LEVEL.get(ref["continuity"], 0):
                continue
            objectives = str(g["design_objective"].iloc[0]).split(",")
            dom = _dominating(g, ref, objectives)
            row = {"problem": ref["label"], "design continuity": level,
                   "reference continuity": ref["continuity"],
                   **{f"reference {k}": ref[k] for k in objectives}}
            if dom is None:
                x, y = objectives[:2]
                near = g[g[x] <= ref[x]]
                why = (f"; at {x} ≤ the reference's the front's lowest {y} is "
                       f"{fmt(near[y].min())}" if len(near) else
                       f"; every front point has more {x}")
                row.update({f"design {k}": np.nan for k in objectives},
                           result=f"none of {len(g)} front points dominates" + why)
            else:
                row.update({f"design {k}": dom[k] for k in objectives},
                           **{f"design {k}": dom[k] for k in shape_columns(df)},
                           result="dominates")
            rows.append(row)
    if rows:
        t = pd.DataFrame(rows)
        out.append(Table(cells(t), "Designs that dominate the reference shapes (all "
                                    "objectives no worse, one better) at the same or a higher "
                                    "continuity class: the one with the largest smallest "
                                    "relative margin"))
    return out


def _fronts_figure(df: pd.DataFrame) -> MplFigure:
    labels = list(dict.fromkeys(df["label"]))
    fig = MplFigure(figsize=(4.2 * len(labels), 3.6))
    colors = {"C0": "#d95f02", "C1": "#1b9e77", "C2": "#7570b3"}
    for k, label in enumerate(labels):
        ax = fig.add_subplot(1, len(labels), k + 1)
        d = df[df["label"] == label]
        objectives = str(d["design_objective"].iloc[0]).split(",")[:2]
        x, y = objectives
        for level, g in d[d["role"] == "front"].groupby("design_continuity"):
            xs = np.maximum(g[x].to_numpy(float), 1e-12)
            ax.plot(xs, g[y], "o", ms=3, color=colors.get(level, "gray"), label=f"front {level}")
        ref = d[d["role"] == "reference"]
        if len(ref):
            r = ref.iloc[0]
            ax.plot(max(float(r[x]), 1e-12), r[y], "*", ms=14, color="black",
                    label=f"reference ({r['continuity']})")
        bound_lines(ax, d, x, "x")
        bound_lines(ax, d, y, "y")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(axis_label(x, angle_unit(d), "log"))
        ax.set_ylabel(axis_label(y, angle_unit(d), "log"))
        ax.set_title(str(label))
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
